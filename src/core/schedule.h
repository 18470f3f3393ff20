// A step as one list of stages run in one parallel region (Box2D v3's solver stages): the
// workers fork once per step, not once per loop. With a fork per loop the second worker
// went to sleep in every serial gap (contacts, rigid bodies) and each wake-up cost tens of
// microseconds, 30 times a frame.
//
// Each stage is cut into tickets. Workers go through the stages in order and claim tickets
// (their own share first, then any left); a ticket of stage s waits until every ticket of
// the stages before s is done. A worker leaves a stage only when all its tickets are
// claimed, and a ticket is only ever waited on after a running thread claimed it, so the
// region never waits for a worker the executor did not start: a worker that joins late
// finds the tickets taken and returns, and with one worker the stages simply run in order.
// Results do not depend on which thread runs a ticket: the tickets of one stage write
// disjoint data.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "pbdeform/executor.h"

namespace pbdeform::core {

struct Stage {
    std::uint8_t op;        // what to run (the caller's enumeration)
    std::uint8_t phase;     // which timing it counts towards (0, 1 or 2)
    std::uint16_t tickets;  // how many disjoint pieces; 1: serial
    std::uint32_t arg;      // op-specific (e.g. a colour's position in the sweep)
    std::uint32_t substep;
    bool external;          // runs on the calling thread between regions (it forks itself)
    double end_ms = 0;      // written by the run: when its last ticket finished
    std::uint64_t claimed = 0;  // the run's: bit j set once a worker took ticket j
};
// Stages are cut into at most this many tickets (one bit each in Stage::claimed).
constexpr std::size_t kMaxTickets = 64;

// The range of piece j of n items cut into `pieces` (piece boundaries depend only on n).
inline std::size_t piece_begin(std::size_t n, std::size_t j, std::size_t pieces) { return n * j / pieces; }

// Runs stages [0, count) with run(stage, ticket, tickets); fills each stage's end_ms (ms
// since `t0`). `run` is called concurrently from the executor's workers. adaptive: choose
// between all workers and one by measured speed (WaitState); else always all.
// Bounds of the adaptive spin before a waiting worker sleeps (pause instructions: about
// 0.02 us each on the CPU measured, so 4096 is about 90 us).
constexpr std::uint32_t kMinSpin = 16, kMaxSpin = 4096;
// A sleep longer than this means the awaited worker was not running (no stage of a step
// lasts that long on a core of its own at the sizes where stages are cut into pieces).
constexpr std::chrono::microseconds kLongSleep{500};

// How runs went, kept by the caller from one run to the next.
struct WaitState {
    std::atomic<std::uint32_t> spin_budget{kMaxSpin};
    // Wall time of recent runs on all workers and on one (exponential averages, ms; < 0:
    // none yet). The faster goes on. On a machine where another process holds a core,
    // workers wait on ones that are off their cores at every hand-over and parallel runs
    // cost 3x serial ones (measured on cube-24: 17-21 ms a frame against 6.7 serial);
    // results are the same either way, so choosing by speed is free. While serial runs are
    // the faster, every kProbeEvery runs kProbeRuns go parallel, to see whether the cores
    // came back; while parallel runs are, none goes serial: a parallel run slowed past the
    // serial figure switches by itself, and probing cost cube-48 its 3 serial runs in 25
    // at twice the time (1.8x on 2 threads where parallel runs gave 2.0x). A probe's figure
    // replaces the stale one, so the first probe after the cores came back switches. Only
    // a run that follows one in its own mode is recorded: the first parallel run after
    // serial ones pays for waking the workers, so a lone probe measured parallel slower
    // than it runs.
    double parallel_ms = -1, serial_ms = -1;
    std::uint64_t runs = 0;
    bool last_parallel = true;
};
constexpr std::uint64_t kProbeEvery = 50, kProbeRuns = 2;

// The adaptive choice for the next run: all workers or one, and whether its time is to be
// recorded (see WaitState).
struct RunMode {
    bool parallel, record;
    bool probe;  // parallel only to probe: its old figure is stale, the new one replaces it
};
inline RunMode choose_mode(WaitState& waits) {
    const std::uint64_t run_index = waits.runs++;
    bool parallel, probe = false;
    if (waits.parallel_ms < 0) {
        parallel = true;
    } else if (waits.serial_ms < 0) {
        parallel = false;
    } else {
        parallel = waits.parallel_ms <= waits.serial_ms;
        probe = !parallel && run_index % kProbeEvery < kProbeRuns;
        parallel = parallel || probe;
    }
    const bool record = run_index > 0 && parallel == waits.last_parallel;  // the very first wakes the workers too
    waits.last_parallel = parallel;
    return {parallel, record, probe};
}
inline void record_run(WaitState& waits, const RunMode& mode, double ms) {
    double& avg = mode.parallel ? waits.parallel_ms : waits.serial_ms;
    if (avg < 0 || mode.probe) {
        avg = ms;
        return;
    }
    // A slow average, and one run counts at most twice it: a run the host held up (a worker
    // off its core for a time slice: 5-10x a frame) moves it by a quarter at most, so only
    // runs slower in a row switch modes. Unclamped, one such run sent a two-thread cube-24
    // world serial until the next probe, 50 runs later: 1.35x over a paired benchmark run
    // where the stages gave 1.84x.
    avg = 0.75 * avg + 0.25 * std::min(ms, 2 * avg);
}

template <class Run>
void run_stages(TaskExecutor& exec, Stage* stages, std::size_t count, Run& run,
                std::chrono::steady_clock::time_point t0, WaitState& waits, bool adaptive) {
    std::atomic<std::uint32_t>& spin_budget = waits.spin_budget;
    const auto now_ms = [t0] {
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    };
    // Results do not depend on the number of workers, so going serial is always allowed.
    RunMode mode{exec.workers() > 1, false, false};
    if (mode.parallel && adaptive) mode = choose_mode(waits);
    const bool parallel = mode.parallel;
    std::size_t s = 0;
    while (s < count) {
        // Stages that fork themselves run here.
        if (stages[s].external) {
            for (std::size_t t = 0; t < stages[s].tickets; ++t) run(stages[s], t, std::size_t(stages[s].tickets));
            stages[s].end_ms = now_ms();
            ++s;
            continue;
        }
        std::size_t e = s, tickets = 0;
        while (e < count && !stages[e].external) tickets += stages[e++].tickets;
        if (!parallel || tickets == e - s) {
            // One worker, or serial stages only (handing them from core to core would cost
            // more than they do): in order, in one call of the executor's (it may bring its
            // own thread, and its exceptions pass through).
            struct Serial {
                Stage* stages;
                std::size_t first, last;
                Run& run;
                decltype(now_ms)& clock;
                void work() {
                    for (std::size_t i = first; i < last; ++i) {
                        for (std::size_t t = 0; t < stages[i].tickets; ++t) run(stages[i], t, std::size_t(stages[i].tickets));
                        stages[i].end_ms = clock();
                    }
                }
            } serial{stages, s, e, run, now_ms};
            exec.parallel_for(1, 1, [&serial](std::size_t, std::size_t) { serial.work(); });
            s = e;
            continue;
        }

        struct Region {
            struct alignas(64) Counter {
                std::atomic<std::uint32_t> n{0};
            };
            Counter done, sleepers;  // own cache lines: every worker writes them
            Counter* arrived;        // per worker: 1 once it has started
            Stage* stages;
            std::size_t first, last;
            Run& run;
            decltype(now_ms)& clock;
            std::atomic<std::uint32_t>& spin_budget;

            // Until `need` tickets are done. Spin first (a hand-over between two busy cores
            // takes well under a microsecond), then sleep on the counter: on a machine that
            // gives this process fewer cores than workers, a spinning worker holds the core
            // the one it waits for needs (measured: 39 ms a frame instead of 8). The spin
            // budget adapts: halved after a sleep that lasted long (the other worker was off
            // its core: spinning is waste there), doubled after a short one (a little more
            // spinning would have done: sleeping at every hand-over of a quiet machine cost
            // 5 us a stage, measured on cube-24), grown after waits that ended late in it.
            void wait_for(std::uint32_t need) {
                if (done.n.load(std::memory_order_acquire) >= need) return;
                const std::uint32_t budget = spin_budget.load(std::memory_order_relaxed);
                for (std::uint32_t spin = 0; spin < budget; ++spin) {
#if defined(__x86_64__)
                    __builtin_ia32_pause();
#endif
                    if (done.n.load(std::memory_order_acquire) >= need) {
                        if (spin > budget / 2) spin_budget.store(std::min(budget + budget / 8 + 1, kMaxSpin), std::memory_order_relaxed);
                        return;
                    }
                }
                const auto t0 = std::chrono::steady_clock::now();
                sleepers.n.fetch_add(1, std::memory_order_seq_cst);
                for (std::uint32_t seen; (seen = done.n.load(std::memory_order_seq_cst)) < need;) done.n.wait(seen, std::memory_order_seq_cst);
                sleepers.n.fetch_sub(1, std::memory_order_relaxed);
                const bool long_sleep = std::chrono::steady_clock::now() - t0 > kLongSleep;
                spin_budget.store(long_sleep ? std::max(budget / 2, kMinSpin) : std::min(2 * budget, kMaxSpin),
                                  std::memory_order_relaxed);
            }

            // Worker `worker` of `workers`. Stage by stage, it takes its own share of the
            // tickets first (ticket j of T belongs to worker j W / T), then any left: the
            // same worker gets the same particles and links in every stage and substep, so
            // they stay in its cache (with one shared counter, which handed tickets out by
            // arrival, the prediction on 2 workers took 1.5 times its share of the profile).
            // Taking the others' too keeps a worker the host slowed from holding up a stage
            // (owners only was no faster on a quiet host). Serial stages are the exception:
            // they stay with worker 0 once it has started (it never passes a ticket of its
            // own, so it takes them in time), which keeps a run of them on one core
            // (cube-24 on 2 workers: 4% faster than when the worker free next took each).
            void work(std::size_t worker, std::size_t workers) {
                arrived[worker].n.store(1, std::memory_order_seq_cst);
                std::uint32_t s_first = 0;  // the stage's first ticket, counted over the region
                for (std::size_t s = first; s < last; s_first += stages[s++].tickets) {
                    Stage& stage = stages[s];
                    const std::uint32_t count = stage.tickets;
                    std::atomic_ref<std::uint64_t> claimed(stage.claimed);
                    const std::uint64_t all = count == 64 ? ~0ull : (1ull << count) - 1;
                    if (claimed.load(std::memory_order_relaxed) == all) continue;
                    const auto own = [&](std::size_t w) { return std::uint32_t((w * count + workers - 1) / workers); };
                    const std::uint32_t lo = own(worker);
                    for (std::uint32_t k = 0; k < count; ++k) {
                        const std::uint32_t j = lo + k < count ? lo + k : lo + k - count;  // own first, then on
                        const std::uint64_t bit = 1ull << j;
                        if (claimed.load(std::memory_order_relaxed) & bit) continue;
                        // A serial stage stays with worker 0 while it runs: taken by the
                        // next worker free, a run of serial stages went from core to core.
                        if (count == 1 && worker != 0 && arrived[0].n.load(std::memory_order_seq_cst)) continue;
                        if (claimed.fetch_or(bit, std::memory_order_relaxed) & bit) continue;
                        // Every ticket before s_first was claimed before this one, by a running thread.
                        wait_for(s_first);
                        run(stage, j, std::size_t(count));
                        const std::uint32_t d = done.n.fetch_add(1, std::memory_order_seq_cst) + 1;
                        if (d == s_first + count) stage.end_ms = clock();
                        // A sleeper registered before its last look at `done` is woken: either it
                        // saw this increment or this load sees it (both sequentially consistent).
                        if (sleepers.n.load(std::memory_order_seq_cst) > 0) done.n.notify_all();
                    }
                }
            }
        };
        const std::size_t workers = std::min(std::size_t(exec.workers()), kMaxTickets);
        typename Region::Counter arrived[kMaxTickets];
        Region region{{}, {}, arrived, stages, s, e, run, now_ms, spin_budget};
        for (std::size_t i = s; i < e; ++i) stages[i].claimed = 0;
        // One reference captured: the executor's std::function holds it without allocating.
        exec.parallel_for(workers, 1, [&region, workers](std::size_t wb, std::size_t we) {
            for (std::size_t w = wb; w < we; ++w) region.work(w, workers);
        });
        s = e;
    }
    if (mode.record) record_run(waits, mode, now_ms());
}

}  // namespace pbdeform::core
