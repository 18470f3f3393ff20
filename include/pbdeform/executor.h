// Threading is injected: the library runs its parallel loops on this interface so an
// engine can hand in its own job system. Results never depend on the worker count:
// every loop body writes disjoint data and nothing is reduced in a worker-dependent order.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>

#include "pbdeform/abi.h"

namespace pbdeform {

class TaskExecutor {
public:
    virtual ~TaskExecutor() = default;
    // Calls body(begin, end) over disjoint sub-ranges covering [0, count), possibly in
    // parallel, and returns when all are done. grain: the smallest useful sub-range.
    virtual void parallel_for(std::size_t count, std::size_t grain,
                              const std::function<void(std::size_t, std::size_t)>& body) = 0;
    virtual int workers() const = 0;
};

// Runs everything on the calling thread.
class SerialExecutor final : public TaskExecutor {
public:
    void parallel_for(std::size_t count, std::size_t,
                      const std::function<void(std::size_t, std::size_t)>& body) override {
        if (count) body(0, count);
    }
    int workers() const override { return 1; }
};

// oneTBB-backed executor; threads = 0 means all cores.
std::unique_ptr<TaskExecutor> make_tbb_executor(int threads);

}  // namespace pbdeform
