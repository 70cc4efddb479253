#!/usr/bin/env bash
# qmp installed as a user would: `cmake --install` into a temporary prefix, then, from an
# unrelated directory with no QMP_* variable set, `qmp eval` and a short `qmp train`; the data
# error when a lone binary has none; and a project built against the installed CMake package.
#   install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1 src=$2
tmp=$(mktemp -d "${TMPDIR:-/tmp}/qmp_install_test.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
unset QMP_DATA_DIR QMP_PRESET_DIR QMP_PLOT_SCRIPT
fail() { echo "install_test: FAIL: $*" >&2; exit 1; }

prefix=$tmp/prefix
cmake --install "$build" --prefix "$prefix" >/dev/null
qmp=$prefix/bin/qmp
for f in bin/qmp share/qmp/presets/maze.toml share/qmp/maze/large_maze.toml share/qmp/models/arm6.xml \
         share/qmp/tools/plot_report.py include/qmp/sim/registry.hpp lib*/cmake/qmp/qmpConfig.cmake; do
  compgen -G "$prefix/$f" >/dev/null || fail "not installed: $f"
done
# No source path is compiled in: the binary finds its data relative to itself.
for d in "$src/sim/data" "$src/rl/presets"; do
  if grep -qaF "$d" "$qmp"; then fail "$qmp contains the source path $d"; fi
done

mkdir "$tmp/elsewhere"
cd "$tmp/elsewhere"
"$qmp" eval --env maze --episodes 1 --threads 1 | grep -q "success" || fail "qmp eval --env maze"
"$qmp" eval --env reacher --episodes 1 --threads 1 | grep -q "success" || fail "qmp eval --env reacher"
"$qmp" train --env maze --method qmp --env-steps 400 --threads 1 --quiet --out run \
  --set env.n_per_task=2 --set sac.hidden=[16,16] --set sac.batch_size=16 --set train.min_buffer=10 \
  --set train.steps_per_update=10 --set train.grad_steps=1 --set eval.interval=200 --set eval.episodes=1
[[ -f run/summary.json ]] || fail "qmp train wrote no run/summary.json"

# A binary without its share/qmp says where it looked and how to point it at the data.
mkdir "$tmp/lonely"
cp "$qmp" "$tmp/lonely/qmp"
if out=$("$tmp/lonely/qmp" train --env maze --method qmp --out run2 2>&1); then fail "a lone binary trained"; fi
[[ "$out" == *"looked in: $tmp/lonely/share/qmp/presets"* && "$out" == *QMP_DATA_DIR* ]] || fail "unclear error: $out"
QMP_DATA_DIR=$prefix/share/qmp "$tmp/lonely/qmp" eval --env maze --episodes 1 --threads 1 >/dev/null ||
  fail "QMP_DATA_DIR does not point a lone binary at the data"

# find_package(qmp) from a project of its own, against the prefix alone.
cmake -S "$src/tests/tools/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$tmp/consumer" -j2 >/dev/null
QMP_DATA_DIR=$prefix/share/qmp "$tmp/consumer/qmp_consumer" > consumer.txt || fail "the consumer failed: $(cat consumer.txt)"
grep -q "^env maze" consumer.txt && grep -q "^method qmp" consumer.txt && grep -q "^maze: 8 instances" consumer.txt ||
  fail "consumer output: $(cat consumer.txt)"
echo "install_test: ok ($prefix: eval, train, data error, find_package(qmp))"
