#!/usr/bin/env bash
# The README's second command: install what is missing, then run three stages.
#   1. release:  Release build in build/ and the whole ctest suite. Extra arguments go to this
#                ctest (e.g. `-L statistical` for the statistical regression tests).
#   2. format:   scripts/check_format.sh (clang-format 14 over every tracked *.cpp/*.hpp).
#   3. sanitize: scripts/sanitize.sh (Debug ASan+UBSan build in build-asan/; the `unit` and
#                `study` tests).
# Every stage runs even when an earlier one failed. The output closes with one summary line per
# stage and the totals over all stages, `N passed, M failed` (the tests of both ctest runs, plus
# one for the format check, plus one for a stage that could not build). Exit status 0 iff all
# three stages passed. `.ci/run` calls this.
set -uo pipefail
# The whole script is one block, read before it runs: editing this file during the half hour
# it runs cannot change what the running copy does.
{
cd "$(dirname "$0")/.."

bash scripts/setup.sh || exit
export BASIN_SKIP_SETUP=1

logs=$(mktemp -d)
trap 'rm -rf "$logs"' EXIT
t0=$SECONDS
fmt_secs() { printf '%dm%02ds' $(($1 / 60)) $(($1 % 60)); }
banner() { printf '\n======== test.sh: %s ========\n' "$*"; }

summary=()
passed=0
failed=0
status=0

# Adds a ctest log's counts to the totals and sets `what` to its closing line ("" when there is
# none). Called directly, not in $(...), so that the totals it adds survive.
# A stage that failed without a failed test (it did not build, or a sanitizer report turned
# up in a test that passed) counts as one failure.
count_ctest() {
  local log=$1 rc=$2 line n f
  line=$(grep -E '^[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+' "$log" | tail -1)
  if [[ $line =~ ([0-9]+)\ tests?\ failed\ out\ of\ ([0-9]+) ]]; then
    f=${BASH_REMATCH[1]} n=${BASH_REMATCH[2]}
    passed=$((passed + n - f))
    failed=$((failed + f))
    ((rc == 0 || f > 0)) || failed=$((failed + 1))
  elif grep -q 'No tests were found' "$log"; then
    line="no tests were found"
    ((rc == 0)) || failed=$((failed + 1))
  else
    ((rc == 0)) || failed=$((failed + 1))
  fi
  what=$line
}
# PASS or FAIL for an exit code. It runs inside $(...), a subshell, so it cannot set `status`:
# every stage sets status itself with `fail_on`.
verdict() { if (($1 == 0)); then echo PASS; else echo FAIL; fi; }
fail_on() { ((${1} == 0)) || status=1; }

# ---- 1. Release build and ctest ----
banner "release build and ctest"
start=$SECONDS
rc=0
bash scripts/build.sh || rc=$?
build_secs=$((SECONDS - start))
start=$SECONDS
if ((rc == 0)); then
  (cd build && ctest --output-on-failure --timeout 900 -j "$(nproc)" "$@") 2>&1 |
    tee "$logs/release"
  rc=${PIPESTATUS[0]}
  count_ctest "$logs/release" "$rc"
else
  : >"$logs/release"
  what="the Release build failed (exit $rc)"
  failed=$((failed + 1))
fi
test_secs=$((SECONDS - start))
fail_on "$rc"
summary+=("release   $(verdict $rc)  build $(fmt_secs $build_secs), ctest $(fmt_secs $test_secs): ${what:-ctest exit $rc}")

# ---- 2. Format check ----
banner "format check"
start=$SECONDS
bash scripts/check_format.sh 2>&1 | tee "$logs/format"
rc=${PIPESTATUS[0]}
if ((rc == 0)); then passed=$((passed + 1)); else failed=$((failed + 1)); fi
what=$(grep -E '^check_format: (all|[0-9]+ of)' "$logs/format" | head -1 | sed 's/^check_format: //')
((rc == 0)) || what="${what:-check_format exit $rc}; fix: bash scripts/check_format.sh --fix"
fail_on "$rc"
summary+=("format    $(verdict $rc)  $(fmt_secs $((SECONDS - start))): $what")

# ---- 3. Sanitizer build and ctest ----
banner "sanitizer (ASan+UBSan) build and ctest"
start=$SECONDS
bash scripts/sanitize.sh 2>&1 | tee "$logs/sanitize"
rc=${PIPESTATUS[0]}
count_ctest "$logs/sanitize" "$rc"
timing=$(grep -E '^sanitize: timing: ' "$logs/sanitize" | tail -1 | sed 's/^sanitize: timing: //')
[[ -n $timing ]] || timing="$(fmt_secs $((SECONDS - start))) (did not reach ctest)"
notes=""
grep -q 'detect_leaks=0' "$logs/sanitize" && notes+="; leak detection OFF (LSan cannot run here)"
grep -q '^sanitize: sanitizer reports found' "$logs/sanitize" &&
  notes+="; sanitizer reports found (see above)"
fail_on "$rc"
summary+=("sanitize  $(verdict $rc)  $timing: ${what:-sanitize.sh exit $rc}$notes")

# ---- Summary: the closing lines. ----
banner "summary ($(fmt_secs $((SECONDS - t0))) in all)"
for s in "${summary[@]}"; do echo "$s"; done
echo "$passed passed, $failed failed"
exit $status
}
