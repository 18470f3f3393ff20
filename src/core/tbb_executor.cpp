#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "pbdeform/executor.h"

namespace pbdeform {

namespace {

class TbbExecutor final : public TaskExecutor {
public:
    explicit TbbExecutor(int threads)
        : arena_(threads > 0 ? threads : tbb::this_task_arena::max_concurrency()) {}

    void parallel_for(std::size_t count, std::size_t grain,
                      const std::function<void(std::size_t, std::size_t)>& body) override {
        if (count == 0) return;
        // Below two grains a fork costs more than it saves.
        if (count < 2 * grain || arena_.max_concurrency() == 1) {
            body(0, count);
            return;
        }
        arena_.execute([&] {
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, grain),
                              [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); },
                              tbb::simple_partitioner());
        });
    }
    int workers() const override { return arena_.max_concurrency(); }

private:
    mutable tbb::task_arena arena_;
};

}  // namespace

std::unique_ptr<TaskExecutor> make_tbb_executor(int threads) { return std::make_unique<TbbExecutor>(threads); }

}  // namespace pbdeform
