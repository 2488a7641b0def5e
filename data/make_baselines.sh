#!/usr/bin/env bash
# Regenerates the baseline results files of the statistical regression suite: every study
# data/studies/NAME.toml is run into data/NAME.h5 with `basin run`. See data/README.md for
# what each baseline pins down and tests/statistical/regression_statistical_test.sh for how
# the suite uses them.
#
# Regenerate the baselines only on purpose: when a change is MEANT to alter the results
# (a fixed bug, a new outcome rule), or when a baseline study changes. A baseline regenerated
# after an unintended change hides the regression the suite exists to catch. After
# regenerating, update the table in data/README.md (date, engine version) with the lines this
# script prints.
#
# Usage: data/make_baselines.sh [BASIN_EXE]     (default: build/basin of this checkout)
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
basin=${1:-$root/build/basin}
if [[ ! -x $basin ]]; then
  echo "make_baselines.sh: $basin is not an executable; build basin first (scripts/build.sh)" \
    "or pass its path" >&2
  exit 2
fi

version=$("$basin" --version)
shopt -s nullglob
studies=("$here"/studies/*.toml)
if ((${#studies[@]} == 0)); then
  echo "make_baselines.sh: no studies in $here/studies" >&2
  exit 2
fi

for toml in "${studies[@]}"; do
  name=$(basename "$toml" .toml)
  out="$here/$name.h5"
  start=$EPOCHREALTIME
  # Every core: the results do not depend on the number of threads (each sample has its own
  # random stream and is integrated on its own; tests/study/test_determinism.cpp).
  "$basin" run "$toml" -o "$out" --overwrite --quiet >/dev/null
  end=$EPOCHREALTIME
  size=$(stat -c %s "$out")
  printf '%s: %s from data/studies/%s.toml, %.1f s, %d kB, %s, %s\n' "$name" "data/$name.h5" \
    "$name" "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')" $((size / 1024)) "$version" "$(date -u +%Y-%m-%d)"
done
