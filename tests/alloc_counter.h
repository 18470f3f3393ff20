// The heap-allocation counter behind the test binary's one replacement of global operator
// new (defined in test_skin.cpp; replacing it is program-wide, so there is exactly one).
// Every allocation on any thread adds one; a test reads it before and after a window.
#pragma once

#include <atomic>

namespace pbdeform_test {
extern std::atomic<long> g_allocations;
}
