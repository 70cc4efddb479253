#!/usr/bin/env bash
# The .deb packages (cpack -G DEB): their contents, their declared dependencies, and the runtime
# package extracted into a temporary root where its qmp runs from an unrelated directory. Nothing
# is installed on the machine (dpkg-deb -x, not dpkg -i).
#   deb_test.sh BUILD_DIR
set -euo pipefail
build=$1
tmp=$(mktemp -d "${TMPDIR:-/tmp}/qmp_deb_test.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
unset QMP_DATA_DIR QMP_PRESET_DIR QMP_PLOT_SCRIPT
fail() { echo "deb_test: FAIL: $*" >&2; exit 1; }

(cd "$tmp" && cpack --config "$build/CPackConfig.cmake" -G DEB -B "$tmp/out" >cpack.log 2>&1) ||
  fail "cpack: $(tail -20 "$tmp/cpack.log")"
run_deb=$(compgen -G "$tmp/out/qmp_*.deb") || fail "no qmp_*.deb"
dev_deb=$(compgen -G "$tmp/out/qmp-dev_*.deb") || fail "no qmp-dev_*.deb"

contents=$(dpkg-deb --contents "$run_deb")
for f in ./usr/bin/qmp ./usr/share/qmp/presets/maze.toml ./usr/share/qmp/maze/large_maze.toml \
         ./usr/share/qmp/models/arm6.xml; do
  grep -q " $f\$" <<<"$contents" || fail "$run_deb lacks $f"
done
dev_contents=$(dpkg-deb --contents "$dev_deb")
for f in /usr/include/qmp/sim/registry.hpp /cmake/qmp/qmpConfig.cmake /libqmp_sim.a; do
  grep -q "$f\$" <<<"$dev_contents" || fail "$dev_deb lacks $f"
done
depends=$(dpkg-deb -f "$run_deb" Depends)
for lib in libbox2d libfmt libgomp libstdc++; do
  [[ "$depends" == *"$lib"* ]] || fail "qmp's Depends lacks $lib: $depends"
done
[[ "$(dpkg-deb -f "$dev_deb" Depends)" == *"qmp (="*libeigen3-dev* ]] || fail "qmp-dev's Depends: $(dpkg-deb -f "$dev_deb" Depends)"

dpkg-deb -x "$run_deb" "$tmp/root"
mkdir "$tmp/elsewhere"
cd "$tmp/elsewhere"
"$tmp/root/usr/bin/qmp" eval --env maze --episodes 1 --threads 1 | grep -q success || fail "the packaged qmp eval"
echo "deb_test: ok ($(basename "$run_deb"), $(basename "$dev_deb"); Depends: $depends)"
