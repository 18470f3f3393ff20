#!/usr/bin/env bash
# Builds Release and runs every benchmark under bench/, three repetitions each, then writes
# bench/results.md: the cube-N hit in pbdeform and Bullet (ms per frame, ns per link
# projection, ratio to Bullet, survival), the thread speedup, the scaling exponent, the
# other benchmarks, and the noise (min / median / max over the repetitions) with the
# machine and its load, since a shared 2-core machine makes every figure noisy.
#   BUILD_DIR (default build-bench), REPS (default 3), BENCH_FILTER (a --benchmark_filter).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build-bench}
reps=${REPS:-3}
filter=${BENCH_FILTER:-.}
jobs=$(nproc 2>/dev/null || echo 2)
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DPBDEFORM_WERROR=ON >/dev/null
fi
targets=()
for src in bench/*.cpp; do targets+=("$(basename "$src" .cpp)"); done
cmake --build "$build" -j "$jobs" --target "${targets[@]}"

out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
for t in "${targets[@]}"; do
  echo "bench: $t" >&2
  # The peers' repetitions interleaved at random: a slow phase of the shared host then
  # falls on pbdeform and Bullet alike instead of on whichever ran during it.
  interleave=()
  [ "$t" = bench_peers ] && interleave=(--benchmark_enable_random_interleaving=true)
  "$build/bench/$t" --benchmark_repetitions="$reps" --benchmark_filter="$filter" "${interleave[@]}" \
    --benchmark_format=console --benchmark_out_format=json --benchmark_out="$out/$t.json" >&2
done
# The two-thread probe again, after everything: it ran first inside bench_peers.
if [ -x "$build/bench/bench_peers" ]; then
  "$build/bench/bench_peers" --benchmark_repetitions="$reps" --benchmark_filter=BM_TwoThreadProbe \
    --benchmark_format=console --benchmark_out_format=json --benchmark_out="$out/probe_after.json" >&2
fi
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
cpu=$(lscpu | sed -n 's/^Model name:[[:space:]]*//p' | head -1)
flags=$(lscpu | grep -o -w -E 'avx2|avx512f' | sort -u | tr '\n' ' ')
kernel_path=$(grep -q -w avx512f /proc/cpuinfo && echo avx512 || (grep -q -w avx2 /proc/cpuinfo && echo avx2 || echo scalar))

# The hand-written end of bench/results.md, from its marker line on, is carried over.
kept=$(mktemp)
trap 'rm -rf "$out" "$kept"' EXIT
[ -f bench/results.md ] && awk 'index($0, "<!-- kept by scripts/bench.sh") == 1 { keep = 1 } keep' bench/results.md > "$kept"

python3 - "$out" "$reps" "$cpu" "$(nproc)" "$flags" "$kernel_path" "$load_before" "$load_after" > bench/results.md <<'PY'
import glob, json, math, os, statistics, sys

out, reps, cpu, cores, flags, kernel, load0, load1 = sys.argv[1:]
runs = {}  # (bench file, run name) -> list of per-repetition entries
for path in sorted(glob.glob(os.path.join(out, "*.json"))):
    data = json.load(open(path))
    for b in data["benchmarks"]:
        if b.get("run_type") != "iteration":
            continue
        runs.setdefault((os.path.basename(path)[:-5], b["run_name"]), []).append(b)

def spread(values, fmt):
    v = sorted(values)
    med = statistics.median(v)
    return (fmt % med) + " (" + (fmt % v[0]) + "-" + (fmt % v[-1]) + ")", med

probe = {}  # ("compute" | "stream", "before" | "after") -> parallelism of each repetition
for (f, name), v in list(runs.items()):
    if name.startswith("BM_TwoThreadProbe"):
        kind = "stream" if name.startswith("BM_TwoThreadProbe/1") else "compute"
        probe[(kind, "after" if f == "probe_after" else "among")] = sorted(r["parallelism"] for r in v)
        del runs[(f, name)]

def args(name):  # BM_X/24/2/iterations:1/manual_time -> [24, 2]
    return [int(p) for p in name.split("/")[1:] if p.isdigit()]

def paired_table(intro, header, runs_by_name, columns):
    # A paired benchmark's table: one row per scene, each column a counter's median (min-max).
    print("\n" + intro + "\n")
    print("| scene | " + " | ".join(header) + " |")
    print("|---" * (len(header) + 1) + "|")
    for (f, name), v in sorted(runs_by_name.items(), key=lambda kv: args(kv[0][1])[0]):
        cells = [spread([r[key] for r in v], fmt)[0] for key, fmt in columns]
        print(f"| cube-{args(name)[0]} | " + " | ".join(cells) + " |")

print("# Benchmark results\n")
print(f"Written by `scripts/bench.sh`. Machine: {cpu}, {cores} cores ({flags.strip()}; link kernel path: {kernel}).")
print(f"Load average before / after the run: {load0} / {load1} (a shared machine: other builds inflate wall times;")
print(f"the CPU ms column of a one-thread run is the steadier figure). Every cell: median (min-max) of {reps} repetitions.\n")

peers = {k: v for k, v in runs.items() if k[0] == "bench_peers"}
if peers:
    print("## The cube-N hit (bench/bench_peers.cpp)\n")
    print("N^3 particles, 0.1 m lattice, 1 g each, 26-neighbour links (compliance 1e-5), dropped 0.5 m; a 10 kg ball (r 0.3 m)")
    print("at 10 m/s hits it at t = 0.5 s; 2 s at 60 Hz, every frame timed. pbdeform: 10 substeps x 1 iteration; Bullet 3.24")
    print("btSoftBody: piterations 10, one step per frame. ns per link projection: whole step / (links x substeps x iterations),")
    print("Bullet: whole step / (links x piterations). Ratio: Bullet's ns per link / pbdeform's (median, one thread each).")
    print("Survived: no lattice tetrahedron inverted at the end, the ball never inside or through the cube (reps that survived / all).")
    print("The repetitions of all these runs are interleaved at random, so a slow phase of the shared host falls on every column alike.\n")
    print("| scene | engine | particles | links | threads | ms per frame | CPU ms per frame | ns per link projection | ratio to Bullet | survived |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    bullet_ns = {}
    for (f, name), v in peers.items():
        if name.startswith("BM_BulletHit"):
            bullet_ns[args(name)[0]] = statistics.median(r["ns_per_link"] for r in v)
    paired = {k: v for k, v in peers.items() if k[1].startswith("BM_PairedHit")}
    paired_threads = {k: v for k, v in peers.items() if k[1].startswith("BM_PairedThreads")}
    for k in list(paired) + list(paired_threads):
        del peers[k]
    rows = []
    for (f, name), v in peers.items():
        a = args(name)
        engine = "Bullet" if name.startswith("BM_BulletHit") else "pbdeform"
        n, threads = a[0], (a[1] if len(a) > 1 else 1)
        ms, ms_med = spread([r["ms_per_frame"] for r in v], "%.2f")
        cms, _ = spread([r["cpu_ms_per_frame"] for r in v], "%.2f")
        ns, ns_med = spread([r["ns_per_link"] for r in v], "%.2f")
        ratio = "%.1fx" % (bullet_ns[n] / ns_med) if engine == "pbdeform" and n in bullet_ns else ""
        ok = sum(1 for r in v if r["survived"] > 0.5)
        inv = max(int(r["inverted_tets"]) for r in v)
        surv = f"{ok}/{len(v)}" + (f" ({inv} tets inverted)" if inv else "")
        rows.append((n, engine != "pbdeform", threads, f"| cube-{n} | {engine} | {int(v[0]['particles'])} | {int(v[0]['links'])} | {threads} | {ms} | {cms} | {ns} | {ratio} | {surv} |"))
    for r in sorted(rows):
        print(r[3])
    if paired:
        paired_table("Paired: both engines in one run, their frames alternated in blocks of 10, so both run in the same\n"
                     "phases of the host (one thread each; median (min-max) over the repetitions).",
                     ["pbdeform ns per link", "Bullet ns per link", "ratio"], paired,
                     [("ns_per_link", "%.2f"), ("bullet_ns_per_link", "%.2f"), ("ratio", "%.1fx")])

    # Thread speedup and scaling, from the medians.
    med = {}
    for (f, name), v in peers.items():
        if name.startswith("BM_PbdeformHit"):
            n, t = args(name)[:2]
            med[(n, t)] = (statistics.median(r["ms_per_frame"] for r in v), v[0]["particles"],
                           min(r["ms_per_frame"] for r in v), max(r["ms_per_frame"] for r in v))
    print("\n### Two threads against one (pbdeform, wall clock)\n")
    if probe:
        def desc(kind):
            return "; ".join(f"{w} the runs " + ", ".join(f"{x:.2f}x" for x in probe[(kind, w)])
                             for w in ("among", "after") if (kind, w) in probe)
        print("What the machine gave two threads during this run (bench_peers' BM_TwoThreadProbe: a loop on one thread,")
        print("then on two at once, each over its own data). A compute loop (2.00x: two whole cores): " + desc("compute") + ".")
        print("A streaming loop over 4 MB, about a cube-24 step's working set (the ceiling for memory-bound stages): "
              + desc("stream") + ".\n")
    print("| scene | 1 thread ms | 2 threads ms | speedup (median) | speedup range (worst-best) |")
    print("|---|---|---|---|---|")
    for n in sorted({k[0] for k in med}):
        if (n, 1) in med and (n, 2) in med:
            one, two = med[(n, 1)], med[(n, 2)]
            print(f"| cube-{n} | {one[0]:.2f} | {two[0]:.2f} | {one[0] / two[0]:.2f}x | {one[2] / two[3]:.2f}-{one[3] / two[2]:.2f}x |")
    if paired_threads:
        paired_table("Paired (BM_PairedThreads): a one-thread and a two-thread world in one run, their frames alternated in\n"
                     "blocks of 10, so both run in the same phases of the host (median (min-max) over the repetitions).",
                     ["1 thread ms", "2 threads ms", "speedup"], paired_threads,
                     [("one_thread_ms", "%.2f"), ("two_threads_ms", "%.2f"), ("speedup", "%.2fx")])
    print("\n### Scaling (pbdeform, one thread)\n")
    pts = sorted((m[1], m[0]) for (n, t), m in med.items() if t == 1)
    if len(pts) >= 2:
        xs = [math.log(p) for p, _ in pts]
        ys = [math.log(ms) for _, ms in pts]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        k = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
        print(f"Least-squares fit of log(ms per frame) against log(particles) over N = "
              f"{', '.join(str(round(p ** (1 / 3))) for p, _ in pts)}: exponent {k:.3f} (1 is linear).\n")
        print("| particles | ms per frame | us per particle per frame |")
        print("|---|---|---|")
        for p, ms in pts:
            print(f"| {int(p)} | {ms:.2f} | {1e3 * ms / p:.3f} |")

others = {k: v for k, v in runs.items() if k[0] != "bench_peers"}
if others:
    print("\n## Other benchmarks\n")
    print("| benchmark | run | real time | counters (median) |")
    print("|---|---|---|---|")
    skip = {"name", "family_index", "per_family_instance_index", "run_name", "run_type", "repetitions",
            "repetition_index", "threads", "iterations", "real_time", "cpu_time", "time_unit"}
    for (f, name), v in sorted(others.items()):
        t, _ = spread([r["real_time"] for r in v], "%.3f")
        keys = [k for k in v[0] if k not in skip and isinstance(v[0][k], (int, float))]
        ctr = ", ".join(f"{k}={statistics.median(r[k] for r in v):.4g}" for k in keys)
        print(f"| {f} | {name} | {t} {v[0]['time_unit']} | {ctr} |")
PY
if [ -s "$kept" ]; then
  { echo; cat "$kept"; } >> bench/results.md
fi
echo "bench: wrote bench/results.md" >&2
