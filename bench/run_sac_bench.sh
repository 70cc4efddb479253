#!/usr/bin/env bash
# SAC update benchmarks in one go: qmp (C++), libtorch (same binary) and PyTorch from Python,
# each peer at its default settings and at PEERS.md's best settings, then a summary table.
#   bench/run_sac_bench.sh [build_dir] [out_dir]       (REPS=5 repetitions, medians reported)
# Build first: cmake --build <build_dir> --target qmp_bench_rl
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${1:-build/sac}
OUT=${2:-$BUILD/sac-bench}
REPS=${REPS:-5}
PY_SECONDS=${PY_SECONDS:-1.5}
BIN=$BUILD/bench/qmp_bench_rl
mkdir -p "$OUT"
if [ "${SUMMARY_ONLY:-0}" != 1 ]; then
# PEERS.md: libtorch/PyTorch's best 2-thread setting is 2 torch threads with one OpenBLAS thread,
# and per-iteration allocation is costly in this VM unless glibc keeps freed memory.
BEST=(OPENBLAS_NUM_THREADS=1 GLIBC_TUNABLES=glibc.malloc.mmap_threshold=16777216:glibc.malloc.trim_threshold=1073741824)
GB=(--benchmark_repetitions="$REPS" --benchmark_report_aggregates_only=true --benchmark_out_format=json)

echo "== qmp (default environment)"
"$BIN" --benchmark_filter='sac_update/qmp/' "${GB[@]}" --benchmark_out="$OUT/qmp.json" \
  --benchmark_context=settings=default >/dev/null
echo "== qmp, every bf16 backend this CPU runs (sac_update/qmp-<backend>/...)"
"$BIN" --benchmark_filter='sac_update/qmp-' "${GB[@]}" --benchmark_out="$OUT/qmp_bf16.json" \
  --benchmark_context=settings=default >/dev/null
echo "== libtorch, default settings"
"$BIN" --benchmark_filter='sac_update/libtorch/' "${GB[@]}" --benchmark_out="$OUT/libtorch_default.json" \
  --benchmark_context=settings=default >/dev/null
echo "== libtorch, best settings: ${BEST[*]}"
env "${BEST[@]}" "$BIN" --benchmark_filter='sac_update/libtorch/' "${GB[@]}" \
  --benchmark_out="$OUT/libtorch_best.json" --benchmark_context=settings=best >/dev/null
for label in default best; do
  echo "== PyTorch from Python, $label settings"
  : >"$OUT/pytorch_$label.jsonl"
  for shape in maze reacher manipulation; do
    for T in 1 5 10; do
      for th in 1 2; do
        if [ "$label" = best ]; then pre=(env "${BEST[@]}"); else pre=(env); fi
        "${pre[@]}" /usr/bin/python3 bench/peers/sac_pytorch.py --shape $shape --tasks $T --threads $th \
          --seconds "$PY_SECONDS" --repetitions 3 --label $label >>"$OUT/pytorch_$label.jsonl"
        if [ "$label" = best ]; then  # bf16 autocast, at the best settings only
          "${pre[@]}" /usr/bin/python3 bench/peers/sac_pytorch.py --shape $shape --tasks $T --threads $th \
            --seconds "$PY_SECONDS" --repetitions 3 --label best --autocast bf16 >>"$OUT/pytorch_bf16.jsonl"
        fi
      done
    done
  done
done

fi

/usr/bin/python3 - "$OUT" <<'PY' | tee "$OUT/summary.md"
import json, sys, os, re
out = sys.argv[1]
rows = {}  # (impl, settings, shape, T, threads) -> dict
def load_gb(path, impl, settings):
    d = json.load(open(path))
    ctx = d["context"]
    for b in d["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        m = re.match(r"sac_update/([\w-]+)/(\w+)/T:(\d+)/threads:(\d+)", b["run_name"])
        name, shape, T, th = m.groups()
        rows[(impl if impl != "qmp-bf16" else name, settings, shape, int(T), int(th))] = {
            "ups": b["task_updates_per_s"], "gflops": b.get("GFLOP", 0),
            "pct": b.get("peak_pct", 0)}
    return ctx
ctx = load_gb(os.path.join(out, "qmp.json"), "qmp", "default")
if os.path.exists(os.path.join(out, "qmp_bf16.json")):
    load_gb(os.path.join(out, "qmp_bf16.json"), "qmp-bf16", "default")
load_gb(os.path.join(out, "libtorch_default.json"), "libtorch", "default")
load_gb(os.path.join(out, "libtorch_best.json"), "libtorch", "best")
for label in ("default", "best", "bf16"):
    path = os.path.join(out, f"pytorch_{label}.jsonl")
    for line in (open(path) if os.path.exists(path) else []):
        r = json.loads(line)
        rows[("pytorch", label, r["shape"], r["tasks"], r["threads"])] = {"ups": r["task_updates_per_s_median"]}
print(f"FMA peak measured in the qmp run: {float(ctx['fma_peak_1t_gflops']):.0f} GFLOP/s (1 thread), "
      f"{float(ctx['fma_peak_2t_gflops']):.0f} GFLOP/s (2 threads); medians of repetitions.\n")
print("| shape | T | thr | qmp task-upd/s | qmp GFLOP/s | % peak | libtorch def | libtorch best | PyTorch def | PyTorch best | x libtorch best | x PyTorch best |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for shape in ("maze", "reacher", "manipulation"):
    for T in (1, 5, 10):
        for th in (1, 2):
            q = rows.get(("qmp", "default", shape, T, th))
            if not q: continue
            g = lambda *k: rows.get(k, {}).get("ups", float("nan"))
            lt_d, lt_b = g("libtorch", "default", shape, T, th), g("libtorch", "best", shape, T, th)
            py_d, py_b = g("pytorch", "default", shape, T, th), g("pytorch", "best", shape, T, th)
            print(f"| {shape} | {T} | {th} | {q['ups']:.0f} | {q['gflops']:.0f} | {q['pct']:.0f} | {lt_d:.0f} | {lt_b:.0f} | "
                  f"{py_d:.0f} | {py_b:.0f} | {q['ups']/lt_b:.1f} | {q['ups']/py_b:.1f} |")
print("\nRatios against each peer's fastest configuration (max over its settings and 1/2 threads), qmp on 2 threads:\n")
print("| shape | T | qmp 2 thr | libtorch fastest | x | PyTorch fastest | x |")
print("|---|---|---|---|---|---|---|")
for shape in ("maze", "reacher", "manipulation"):
    for T in (1, 5, 10):
        q = rows.get(("qmp", "default", shape, T, 2))
        if not q: continue
        lt = max(rows.get(("libtorch", s, shape, T, th), {}).get("ups", 0) for s in ("default", "best") for th in (1, 2))
        py = max(rows.get(("pytorch", s, shape, T, th), {}).get("ups", 0) for s in ("default", "best") for th in (1, 2))
        ratio = lambda p: f"{q['ups']/p:.1f}" if p > 0 else "n/a"
        print(f"| {shape} | {T} | {q['ups']:.0f} | {lt:.0f} | {ratio(lt)} | {py:.0f} | {ratio(py)} |")
bf16 = sorted({k[0] for k in rows if k[0].startswith("qmp-")})
for be in bf16:
    print(f"\nbf16 products ({be[4:]}) against qmp FP32 and PyTorch with bf16 autocast (best settings), same run:\n")
    print("| shape | T | thr | qmp fp32 | qmp bf16 | x qmp fp32 | bf16 % of FP32 peak | PyTorch fp32 best | PyTorch bf16 autocast | x PyTorch bf16 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for shape in ("maze", "reacher", "manipulation"):
        for T in (1, 5, 10):
            for th in (1, 2):
                q, b = rows.get(("qmp", "default", shape, T, th)), rows.get((be, "default", shape, T, th))
                if not q or not b: continue
                p32 = rows.get(("pytorch", "best", shape, T, th), {}).get("ups", float("nan"))
                p16 = rows.get(("pytorch", "bf16", shape, T, th), {}).get("ups", float("nan"))
                print(f"| {shape} | {T} | {th} | {q['ups']:.0f} | {b['ups']:.0f} | {b['ups']/q['ups']:.2f} | {b['pct']:.0f} | "
                      f"{p32:.0f} | {p16:.0f} | {b['ups']/p16:.1f} |")
PY
