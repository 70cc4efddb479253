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
ctest --preset "$preset"
