#!/usr/bin/env bash
# tools/cmake/build_commit.cmake on a scratch git repository: the name follows commits and
# uncommitted edits at every run, an unchanged tree leaves the file untouched (so nothing
# recompiles), and outside git the name is "unknown".
#   build_commit_test.sh SOURCE_DIR
set -euo pipefail
script=$1/tools/cmake/build_commit.cmake
tmp=$(mktemp -d "${TMPDIR:-/tmp}/qmp_build_commit_test.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "build_commit_test: FAIL: $*" >&2; exit 1; }
out=$tmp/build_commit.cpp
generate() { cmake -DSOURCE_DIR="$1" -DOUT="$out" -P "$script"; }
named() { grep -qF "return \"$1\";" "$out" || fail "expected \"$1\", got: $(grep return "$out")"; }
git_() { git -C "$tmp/repo" -c user.name=test -c user.email=test@example.invalid "$@"; }

mkdir "$tmp/repo" "$tmp/not_git"
git_ init -q
echo a > "$tmp/repo/file"
git_ add file
git_ commit -qm first
generate "$tmp/repo"
named "$(git_ rev-parse --short=12 HEAD)"

touch -d '2000-01-01 00:00:00' "$out"
generate "$tmp/repo"
[ "$(stat -c %Y "$out")" = "$(date -d '2000-01-01 00:00:00' +%s)" ] || fail "an unchanged name rewrote the file"

echo b > "$tmp/repo/file"
generate "$tmp/repo"
named "$(git_ rev-parse --short=12 HEAD)-dirty"

git_ commit -qam second
generate "$tmp/repo"
named "$(git_ rev-parse --short=12 HEAD)"

generate "$tmp/not_git"
named unknown
echo "build_commit_test: ok"
