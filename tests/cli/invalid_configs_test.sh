#!/usr/bin/env bash
# Invalid input is rejected before any work (docs/MODEL.md#failure-behaviour): for every study
# in tests/data/invalid_configs, `basin run`, `basin validate` and `basin falsify` exit with code 2, print a
# message on stderr that contains the file's expected fragment (its first line,
# `# expect: ...`) and names FILE:LINE: (its second line, `# line: N`), and create or touch no
# output file.
#
# Usage: invalid_configs_test.sh BASIN_EXE SCRATCH_DIR   (BASIN_SOURCE_DIR locates the data)
set -u

basin="$1"
scratch="$2"
src="${BASIN_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}"
data="$src/tests/data/invalid_configs"
mkdir -p "$scratch"

passed=0
failed=0
fail() {
  echo "FAIL: $*" >&2
  failed=$((failed + 1))
}

# Runs "$@" with stderr captured; sets rc and err.
capture() {
  err="$("$@" 2>&1 >/dev/null)"
  rc=$?
}

# check NAME FRAGMENT LOCATION: the last command must have exited 2 with both in stderr.
check() {
  local name="$1" fragment="$2" location="$3" ok=1
  if [ "$rc" -ne 2 ]; then
    fail "$name: exit code $rc, expected 2; stderr: $err"
    ok=0
  elif ! grep -qF -- "$fragment" <<<"$err"; then
    fail "$name: stderr lacks '$fragment'; stderr: $err"
    ok=0
  elif ! grep -qF -- "$location" <<<"$err"; then
    fail "$name: stderr does not name '$location'; stderr: $err"
    ok=0
  fi
  [ "$ok" -eq 1 ] && passed=$((passed + 1))
}

shopt -s nullglob
files=("$data"/*.toml)
if [ "${#files[@]}" -lt 30 ]; then
  fail "only ${#files[@]} invalid configs in $data (expected at least 30)"
fi

out="$scratch/out.h5"
existing="$scratch/existing.h5"
for file in "${files[@]}"; do
  name="$(basename "$file")"
  fragment="$(sed -n '1s/^# expect: //p' "$file")"
  line="$(sed -n '2s/^# line: //p' "$file")"
  if [ -z "$fragment" ]; then
    fail "$name: first line is not '# expect: FRAGMENT'"
    continue
  fi
  location="$name:"
  [ -n "$line" ] && location="$name:$line:"

  rm -f "$out" "$out.partial"
  capture "$basin" run "$file" -o "$out" --quiet
  check "run $name" "$fragment" "$location"
  for f in "$out" "$out.partial"; do
    if [ -e "$f" ]; then
      fail "run $name: created $f"
      rm -f "$f"
    fi
  done

  # An existing output file is not touched either, even with --overwrite.
  printf 'not an HDF5 file; must survive\n' >"$existing"
  touch -d '2001-01-01 00:00:00' "$existing"
  before="$(stat -c '%Y %s' "$existing")"
  capture "$basin" run "$file" -o "$existing" --overwrite --quiet
  check "run --overwrite $name" "$fragment" "$location"
  if [ "$(stat -c '%Y %s' "$existing" 2>/dev/null)" != "$before" ] ||
    ! grep -q 'must survive' "$existing" 2>/dev/null; then
    fail "run --overwrite $name: the existing output file was modified"
  fi
  [ -e "$existing.partial" ] && fail "run --overwrite $name: created $existing.partial"
  rm -f "$existing" "$existing.partial"

  capture "$basin" validate "$file"
  check "validate $name" "$fragment" "$location"

  capture "$basin" falsify "$file" --quiet
  check "falsify $name" "$fragment" "$location"
done

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
