#!/usr/bin/env bash
# The build enforces the layers (docs/ARCHITECTURE.md): each engine layer compiles against an
# include view (build/layers/<layer>/) that holds only itself and the layers below it. For every
# layer this test preprocesses one translation unit per representative header of every layer,
# with that layer's view, and requires: a header of an allowed (lower or same) layer is found
# with everything it includes; a header of any other layer is not found. The allowed sets are
# written out below, independently of CMakeLists.txt, so a change to the layering in either
# place shows up here.
#
# Usage (ctest passes both): layering_test.sh BASIN_EXE SCRATCH_DIR
set -u
source "$(dirname "$0")/../support/harness.sh"
basin="$1"
layers_dir="$(cd "$(dirname "$basin")" && pwd)/layers"
enter_scratch "$2"
SCRATCH="$PWD"
[ -d "$layers_dir" ] || { echo "no include views at $layers_dir" >&2; exit 1; }

# One header per layer.
declare -A header=(
  [model]=model/config.hpp [dynamics]=dynamics/closed_loop.hpp [sampling]=sampling/rng.hpp
  [stats]=stats/stats.hpp [run]=run/run.hpp [perturb]=perturb/registry.hpp
  [io]=io/results_file.hpp [study]=study/runner.hpp [compare]=compare/compare.hpp
  [cli]=cli/commands.hpp)
# What each layer may include (itself and everything below it).
declare -A allowed=(
  [model]="model"
  [dynamics]="model dynamics"
  [sampling]="model sampling"
  [stats]="model stats"
  [run]="model dynamics run"
  [perturb]="model dynamics sampling perturb"
  [io]="model dynamics sampling perturb io"
  [study]="model dynamics sampling stats run perturb io study"
  [compare]="model dynamics sampling stats run perturb io study compare"
  [cli]="model dynamics sampling stats run perturb io study compare cli")

flags=(-std=c++20 -E -o /dev/null -I/usr/include/eigen3 -I/usr/include/hdf5/serial)
for layer in "${!allowed[@]}"; do
  view="$layers_dir/$layer"
  [ -d "$view" ] || { bad "layer $layer has no include view"; continue; }
  for other in "${!header[@]}"; do
    src="$SCRATCH/${layer}_includes_${other}.cpp"
    printf '#include "%s"\n' "${header[$other]}" >"$src"
    out="$(c++ "${flags[@]}" -I"$view" "$src" 2>&1)"
    rc=$?
    if [[ " ${allowed[$layer]} " == *" $other "* ]]; then
      check "$layer may include ${header[$other]}" test "$rc" -eq 0
      [ "$rc" -eq 0 ] || echo "$out" | head -5 >&2
    else
      if [ "$rc" -ne 0 ] && grep -q "No such file or directory" <<<"$out"; then
        ok "$layer cannot include ${header[$other]}"
      else
        bad "$layer can include ${header[$other]} (an upward or sideways include compiled)"
      fi
    fi
  done
done
finish
