#!/usr/bin/env bash
# Checks that every tracked *.cpp / *.hpp is formatted as the checked-in .clang-format asks
# (clang-format 14, Debian 12's). Prints the files that differ and exits 1 when any does.
#
#   bash scripts/check_format.sh          # check only; changes nothing
#   bash scripts/check_format.sh --fix    # format the differing files in place
#
# Works from any directory. CLANG_FORMAT=/path/to/clang-format overrides the binary.
set -euo pipefail

usage() { sed -n '2,8s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; }

fix=0
case "${1:-}" in
  "") ;;
  --fix) fix=1 ;;
  -h | --help) usage; exit 0 ;;
  *) echo "check_format: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
esac
(($# <= 1)) || { echo "check_format: too many arguments" >&2; usage >&2; exit 2; }

root=$(git -C "$(dirname "${BASH_SOURCE[0]}")" rev-parse --show-toplevel)
cd "$root"

cf=${CLANG_FORMAT:-}
if [[ -z $cf ]]; then
  for c in clang-format-14 clang-format; do
    if command -v "$c" >/dev/null; then cf=$c; break; fi
  done
fi
if [[ -z $cf ]] || ! command -v "$cf" >/dev/null; then
  echo "check_format: clang-format not found; install it with: bash scripts/setup.sh" >&2
  exit 3
fi
version=$("$cf" --version)
if [[ ! $version =~ version\ 14\. ]]; then
  echo "check_format: note: .clang-format is tuned for clang-format 14; using: $version" >&2
fi

# Tracked files only (git's '*' matches across '/'); skip those deleted in the work tree.
files=()
while IFS= read -r -d '' f; do
  [[ -f $f ]] && files+=("$f")
done < <(git ls-files -z -- '*.cpp' '*.hpp')

# One clang-format call for all files; each violation is reported as
# "FILE:LINE:COL: error: code should be clang-formatted [-Wclang-format-violations]".
rc=0
out=$("$cf" --dry-run --Werror -- "${files[@]}" 2>&1) || rc=$?
declare -A places=()
differ=()
while IFS= read -r line; do
  [[ $line =~ ^(.+):[0-9]+:[0-9]+:\ (error|warning):\ .*clang-format-violations ]] || continue
  f=${BASH_REMATCH[1]}
  [[ -n ${places[$f]:-} ]] || differ+=("$f")
  places[$f]=$((${places[$f]:-0} + 1))
done <<<"$out"
if ((rc != 0 && ${#differ[@]} == 0)); then
  echo "check_format: $cf failed (exit $rc):" >&2
  echo "$out" >&2
  exit 3
fi
for f in "${differ[@]}"; do
  n=${places[$f]}
  echo "  $f  ($n place$( ((n == 1)) || echo s))"
done

if ((${#differ[@]} == 0)); then
  echo "check_format: all ${#files[@]} files formatted ($version)"
  exit 0
fi

if ((fix)); then
  "$cf" -i -- "${differ[@]}"
  echo "check_format: formatted ${#differ[@]} of ${#files[@]} files in place (listed above)"
  exit 0
fi

echo "check_format: ${#differ[@]} of ${#files[@]} files are not formatted (listed above)."
echo "check_format: see the changes with: clang-format --dry-run FILE"
echo "check_format: fix them with:        bash scripts/check_format.sh --fix"
exit 1
