#!/usr/bin/env bash
# Set up (install what is missing), build the release preset, and run the default experiment:
# QMP against Separated on the Multistage Reacher with the authors' released-code settings
# (--preset authors), seed 0 of each side by side (one per core), 400k env steps per run. Then
# the rliable statistics and figures of these two runs, and of the 10-seed result committed in
# docs/runs/reacher10 (docs/RESULTS.md, 600k env steps), whose seed-0 runs these two are the
# first 400k env steps of.
# About 12 minutes on 2 idle cores, build included (README).
# (The scripted experts: `qmp eval --env reacher --policy expert`; the kernel benchmarks:
# build/release/bench/qmp_bench_kernels.)
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)" --target qmp  # only the CLI; tools/test.sh builds the rest
qmp=build/release/qmp
out=runs/quickstart
rm -rf "$out"
mkdir -p "$out"
# The docs' 10-seed runs were made with these settings, in FP32, so these runs are of the same
# distribution as their seed 0 (not the same bits: those predate the 2026-12-18 rounding change,
# README "What it shows"). sac.precision=bf16 runs faster and learns the same (docs/RESULTS.md).
common=(--env reacher --preset authors --env-steps 400000 --set eval.interval=25000
        --set train.checkpoint_every=4 --set sac.precision=fp32 --threads 1)
"$qmp" train --method separated --seed 0 "${common[@]}" --plain --out "$out/separated/seed0" \
  > "$out/separated.log" 2>&1 &
separated=$!
"$qmp" train --method qmp --seed 0 "${common[@]}" --out "$out/qmp/seed0"
wait "$separated" || { echo "quickstart: the Separated run failed; see $out/separated.log" >&2; exit 1; }
tail -n 1 "$out/separated.log"
echo
echo "== This machine's two runs (one seed each: the intervals below are descriptive only) =="
"$qmp" report "$out/qmp" "$out/separated" --plots "$out/report"
echo
echo "== The committed 10-seed result (docs/RESULTS.md) =="
"$qmp" report docs/runs/reacher10 --plots "$out/report10"
echo
echo "quickstart: figures and tables in $out/report/README.md and $out/report10/README.md"
