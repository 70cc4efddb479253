#!/usr/bin/env bash
# Set up (install what is missing), build the release preset, and run the default experiment:
# QMP against Separated on the 10-task maze (paper's Table 1 settings), 2 seeds each (one per
# core), 180k env steps per run, the budget of docs/RESULTS.md's maze table, then the table of
# final success and the plots. About 10 minutes on 2 idle cores, build included (README).
# (The scripted expert and the kernel benchmarks: `qmp eval --env maze --policy expert` and
# build/release/bench/qmp_bench_kernels.)
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)"
out=runs/quickstart
rm -rf "$out"
for method in qmp separated; do
  build/release/qmp train --env maze --method "$method" --seeds 0-1 --env-steps 180000 \
    --set eval.interval=30000 --out "$out/$method"
done
echo
build/release/qmp report "$out"
echo
tools/plot_runs.py "$out" --out "$out/plots"
