#!/usr/bin/env bash
# Installs, from Debian's packages, whatever qmp's build, tests and peer benchmarks need and
# the machine lacks. Does nothing (and needs no network) when everything is present.
#
#   tools/setup.sh            build + test deps, and the reference peers (MuJoCo, libtorch)
#   QMP_NO_PEERS=1 tools/setup.sh   build + test deps only
set -euo pipefail

build_pkgs=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev        # Eigen 3.4: dense products
  libbox2d-dev         # Box2D 2.4: maze physics
  libgtest-dev libgmock-dev
  libbenchmark-dev     # Google Benchmark (optional: without it the benchmarks are not built)
  libcli11-dev         # the qmp command line
  libtomlplusplus-dev  # configs and maze layouts
  nlohmann-json3-dev   # summary.json, eval --json
  libfmt-dev
  libpugixml-dev       # MJCF models
  libxxhash-dev        # checkpoint checksums
  pybind11-dev         # the qmp Python module (tools/python), for Debian's /usr/bin/python3
  python3-dev          # the headers the module is compiled against
  python3-numpy python3-pytest  # its arrays and its tests (tests/tools/python)
  openmpi-bin          # tests/tools/sweep_mpirun.sh: qmp sweep under mpirun (qmp itself needs no MPI)
  python3-matplotlib   # tools/plot_report.py (Debian's /usr/bin/python3)
  python3-scipy        # tests/tools/report_scipy_check.py checks qmp report against scipy
  dpkg-dev file        # cpack -G DEB: dpkg-shlibdeps declares the .deb's dependencies (tests/tools/deb_test.sh)
)
# References, not runtime dependencies: the build uses them only when found.
# OpenBLAS: without it libtorch and numpy fall back to the reference netlib BLAS (libblas3),
# about 30x slower, which would make the peers look far worse than they are.
peer_pkgs=(libmujoco-dev libtorch-dev python3-torch libopenblas0-pthread)

wanted=("${build_pkgs[@]}")
if [[ "${QMP_NO_PEERS:-0}" != 1 ]]; then wanted+=("${peer_pkgs[@]}"); fi

missing=()
for p in "${wanted[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi

echo "setup: installing ${missing[*]}" >&2
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO=sudo; fi
export DEBIAN_FRONTEND=noninteractive
# A fresh machine may have empty package lists.
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done" >&2
