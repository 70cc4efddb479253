#!/usr/bin/env bash
# Set up (install what is missing), build the release preset, and run every test.
#   tools/test.sh              release build + tests
#   tools/test.sh sanitize     the same under AddressSanitizer + UndefinedBehaviorSanitizer
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
tools/setup.sh
cmake --preset "$preset" >/dev/null
# The compiler's warnings are counted and repeated at the end of the build, where they are seen
# (the build is warning-free with Debian 12's GCC; the count covers what this build recompiled).
# With QMP_FAIL_ON_WARNINGS=1 (.ci/run sets it) any warning fails the run, after the tests.
build_log=$(mktemp)
trap 'rm -f "$build_log"' EXIT
cmake --build --preset "$preset" -j"$(nproc)" 2>&1 | tee "$build_log"
warnings=$(grep -c 'warning:' "$build_log" || true)
echo "build: $warnings compiler warning(s) in the $preset build"
grep 'warning:' "$build_log" | sort | uniq -c | sort -rn | head -20 || true
# Which product backends this CPU runs, and so which backend tests ran or were skipped.
"build/$preset/qmp" info --seconds 0.05 | sed -n '/^CPU/p;/^GEMM/,$p'
ctest --preset "$preset"
if [[ "${QMP_FAIL_ON_WARNINGS:-0}" == 1 && "$warnings" -gt 0 ]]; then
  echo "build: failing: $warnings compiler warning(s) (listed after the build above); QMP_FAIL_ON_WARNINGS=1" >&2
  exit 1
fi
