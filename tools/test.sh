#!/usr/bin/env bash
# Set up (install what is missing), build the release preset, and run every test.
#   tools/test.sh              release build + tests
#   tools/test.sh sanitize     the same under AddressSanitizer + UndefinedBehaviorSanitizer
set -euo pipefail
cd "$(dirname "$0")/.."
preset="${1:-release}"
tools/setup.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset" -j"$(nproc)"
# Which product backends this CPU runs, and so which backend tests ran or were skipped.
"build/$preset/qmp" info --seconds 0.05 | sed -n '/^CPU/p;/^GEMM/,$p'
ctest --preset "$preset"
