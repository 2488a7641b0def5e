#!/usr/bin/env bash
# The installed library (docs/ARCHITECTURE.md#installing): `cmake --install` of the build into
# a scratch prefix lays out bin/, include/basin/ (with the engine's include paths), the static
# libraries and lib/cmake/basin/ (config, version, targets); then examples/, a separate CMake
# project, is configured against that prefix alone (find_package(basin), basin::engine), built
# and run: one closed-loop run of law (1.4) whose printed Lyapunov function V(t) must never
# increase and must end far below V(0), and which converges.
#
# Usage: install_test.sh BASIN_EXE SCRATCH_DIR (the build directory is the executable's).
set -uo pipefail

basin=${1:?usage: install_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: install_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=$(cd "$(dirname "$basin")" && pwd)
source "$here/../support/harness.sh"
enter_scratch "$scratch"
prefix=$PWD/prefix

if cmake --install "$build" --prefix "$prefix" >install.log 2>&1; then
  ok "cmake --install $build --prefix $prefix"
else
  bad "cmake --install failed: $(tail -5 install.log)"
  finish
  exit 1
fi
for f in bin/basin include/basin/model/config.hpp include/basin/dynamics/closed_loop.hpp \
  include/basin/dynamics/laws/full_state.hpp include/basin/study/sample.hpp \
  include/basin/stats/stats.hpp include/basin/cli/options.hpp lib/libbasin_model.a \
  lib/libbasin_cli.a lib/cmake/basin/basinConfig.cmake lib/cmake/basin/basinConfigVersion.cmake \
  lib/cmake/basin/basinTargets.cmake; do
  [[ -f $prefix/$f ]] && ok "installed $f" || bad "not installed: $f"
done
"$prefix/bin/basin" --version >out.txt 2>&1 && grep -q "^basin [0-9]" out.txt &&
  ok "installed basin --version: $(cat out.txt)" || bad "installed basin --version: $(cat out.txt)"
# The installed config must not point back into the source or build tree.
if grep -rlE "$root|$build" "$prefix/lib/cmake/basin" >leaks.txt; then
  bad "lib/cmake/basin names the source or build tree: $(cat leaks.txt)"
else
  ok "lib/cmake/basin is relocatable (no source or build paths)"
fi

generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
# A sanitizer build's static libraries need the sanitizer runtime in the consumer too.
if grep -q "^BASIN_SANITIZE:BOOL=ON" "$build/CMakeCache.txt" 2>/dev/null; then
  launcher+=(-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined
    -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined)
fi
if cmake -S "$root/examples" -B ex "${generator[@]}" "${launcher[@]}" \
  -DCMAKE_PREFIX_PATH="$prefix" >configure.log 2>&1; then
  ok "examples/ configures with find_package(basin) from the prefix"
else
  bad "examples/ does not configure: $(tail -20 configure.log)"
  finish
  exit 1
fi
if cmake --build ex >build.log 2>&1; then
  ok "examples/ builds against the installed headers and libraries"
else
  bad "examples/ does not build: $(tail -30 build.log)"
  finish
  exit 1
fi
./ex/closed_loop_v >out.txt 2>err.txt
rc=$?
((rc == 0)) && ok "closed_loop_v runs and converges (exit 0)" ||
  bad "closed_loop_v: exit $rc: $(tail -3 out.txt) $(cat err.txt)"
/usr/bin/python3 - out.txt <<'PY' && ok "V(t) printed by the step observer never increases and ends < 1e-5 V(0)" ||
import sys
lines = open(sys.argv[1]).read().splitlines()
rows = [tuple(map(float, l.split())) for l in lines if not l.startswith("V0")]
assert len(rows) >= 5, f"only {len(rows)} steps printed"
t = [r[0] for r in rows]
v = [r[1] for r in rows]
assert t == sorted(t) and t[0] == 0.0, "times not increasing from 0"
# V' <= 0 for law (1.4): allow only the integrator's rounding (relative 1e-9) as increase.
for a, b in zip(v, v[1:]):
    assert b <= a * (1 + 1e-9) + 1e-15, f"V increased: {a} -> {b}"
assert v[-1] < 1e-5 * v[0], f"V fell only from {v[0]} to {v[-1]}"
assert lines[-1].startswith("V0 = ") and "outcome = converged" in lines[-1], lines[-1]
PY
  bad "V(t) output: $(head -3 out.txt) ... $(tail -2 out.txt)"
finish
