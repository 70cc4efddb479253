#!/usr/bin/env bash
# Set up (install what is missing), build the release preset, and run the main job on its
# built-in default. Until the trainer lands this is: `qmp --help`, the scripted maze expert
# against the random floor, and the kernel benchmark summary (ours beside libtorch, with the
# machine's FMA peak measured in the same run).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)"
build/release/qmp --help
echo
for policy in expert random; do
  build/release/qmp eval --env maze --policy "$policy" --episodes 10 --seed 0
  echo
done
build/release/bench/qmp_bench_kernels \
  --benchmark_filter='FmaPeak|MlpForwardBackward/in:25/out:8/batch:256|MlpTrainStep/in:25|TorchMlpTrainStep/in:25' \
  --benchmark_min_time=0.2
