// The C++ API passes standard containers by value and by reference, so a consumer must use
// the standard library in the mode pbdeform was built with. libstdc++'s debug mode changes
// every container's layout: mixing the two fails at run time in nonsensical ways (a vector read
// as another), so it is refused here, at compile time. The C API (pbdeform/pbdeform.h) has no
// C++ types and works from any mode.
#pragma once

#if defined(_GLIBCXX_DEBUG) && !defined(PBDEFORM_BUILT_WITH_GLIBCXX_DEBUG)
#error "pbdeform: the C++ API cannot be used with -D_GLIBCXX_DEBUG (its containers have another layout than the library's); build this file without it, or use the C API in pbdeform/pbdeform.h"
#endif
