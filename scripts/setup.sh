#!/usr/bin/env bash
# Installs the Debian packages basin needs, when any is missing. Idempotent:
# on a machine that has them all it does nothing and asks for no privileges.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libboost-dev libboost-math-dev libtbb-dev
  libhdf5-dev hdf5-tools catch2 time
  libtomlplusplus-dev libcli11-dev libfmt-dev
  libnlopt-cxx-dev  # derivative-free optimisers for [falsify] refine_method (docs/MODEL.md)
  libxsimd-dev  # the SIMD lane kernels, dispatched at run time (docs/PERFORMANCE.md)
  clang-format
  python3-numpy python3-h5py python3-matplotlib python3-scipy
  pybind11-dev python3-dev python3-pandas python3-xarray python3-venv chromium  # python/ (docs/PYTHON.md)
  python3-plotly  # the report's interactive figures, plotly.js inlined (docs/PLOTS.md#interactive)
  openmpi-bin libopenmpi-dev  # optional for the build: `mpirun -n P basin run` (docs/CLUSTER.md)
  python3-h5netcdf python3-netcdf4  # named dimensions of results format 3
  python3-clang-14  # libclang for scripts/config_walk.py (tests/layers/config_walk_test.sh)
  python3-openturns  # the independent reference of the rare-event estimators (tests/python/openturns_reference_test.py)
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages present" >&2
  exit 0
fi

sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 3; }
  sudo_cmd=(sudo)
fi

echo "setup: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
