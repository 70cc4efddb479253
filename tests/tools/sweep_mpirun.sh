#!/usr/bin/env bash
# A 2-rank sweep under Open MPI's mpirun on this machine: every cell runs exactly once.
#   tests/tools/sweep_mpirun.sh QMP_BINARY
set -euo pipefail
qmp="$1"
dir=$(mktemp -d /tmp/qmp_sweep_mpirun.XXXXXX)
trap 'rm -rf "$dir"' EXIT
cat > "$dir/spec.toml" <<'SPEC'
envs = ["point"]
methods = ["qmp", "separated"]
seeds = "0-2"
env_steps = 2000
[set]
"sac.hidden" = [16, 16]
"sac.batch_size" = 16
"train.min_buffer" = 32
"eval.interval" = 500
"eval.episodes" = 2
SPEC
# CI may run as root; Open MPI refuses that without these.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mpirun --oversubscribe -np 2 "$qmp" sweep "$dir/spec.toml" --out "$dir/out" --jobs 1 --quiet
test -f "$dir/out/sweep.json" && test -f "$dir/out/sweep.rank1.json"
cells=0
for log in "$dir"/out/point/*/seed*/train.log; do
  starts=$(grep -c ': starting,' "$log" || true)
  if [[ "$starts" != 1 ]]; then echo "FAIL: $log started $starts times"; cat "$log"; exit 1; fi
  test -f "$(dirname "$log")/summary.json"
  cells=$((cells + 1))
done
if [[ "$cells" != 6 ]]; then echo "FAIL: $cells cells ran, expected 6"; exit 1; fi
echo "sweep under mpirun -np 2: 6 cells, each run exactly once"
