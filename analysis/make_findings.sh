#!/usr/bin/env bash
# Regenerates the evidence behind docs/FINDINGS.md: runs every study in studies/ (all cores),
# writes results/<name>.h5, the figures in docs/figures/ and the summary tables in
# docs/findings_tables.md. Usage: bash analysis/make_findings.sh [study names...]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh >/dev/null
studies=("$@")
if ((${#studies[@]} == 0)); then
  for f in studies/*.toml; do studies+=("$(basename "$f" .toml)"); done
fi
mkdir -p results docs/figures
for s in "${studies[@]}"; do
  echo "== $s" >&2
  ./build/basin run "studies/$s.toml" -o "results/$s.h5" --overwrite --quiet > "results/$s.txt"
  /usr/bin/python3 analysis/basin_plots.py "results/$s.h5" -o docs/figures --prefix "$s" >/dev/null
done
# The tables cover every study whose results exist, not only the ones just run.
all=()
for f in studies/*.toml; do all+=("$(basename "$f" .toml)"); done
/usr/bin/python3 analysis/findings_tables.py results docs/findings_tables.md "${all[@]}"
echo "wrote docs/findings_tables.md and docs/figures/" >&2
