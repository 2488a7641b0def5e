# Shared by the script tests: sourced, not run. Provides a clean scratch directory, pass/fail
# counting and the closing `N passed, M failed` line that ctest's output is read by.
#
#   source "$(dirname "$0")/../support/harness.sh"
#   enter_scratch "$scratch"        # create, empty and cd into it
#   ok MSG / bad MSG                # count a pass / a failure
#   check MSG COMMAND...            # pass when COMMAND succeeds
#   expect CODE MSG ARGS...         # run "$basin" ARGS (stdout → out.txt, stderr → err.txt)
#                                   # and pass when it exits with CODE
#   finish                          # print the counts; the script's status is 0 iff none failed

passed=0
failed=0

enter_scratch() {
  mkdir -p "$1"
  rm -rf "${1:?}"/*
  cd "$1" || exit 3
}

ok() { passed=$((passed + 1)); echo "PASS: $*"; }
bad() { failed=$((failed + 1)); echo "FAIL: $*"; }

check() {
  local what=$1
  shift
  if "$@"; then ok "$what"; else bad "$what"; fi
}

expect() {
  local want=$1 what=$2
  shift 2
  "$basin" "$@" >out.txt 2>err.txt
  local rc=$?
  if ((rc == want)); then
    ok "$what (exit $rc)"
  else
    bad "$what: exit $rc, expected $want; stdout: $(head -c 300 out.txt); stderr:" \
      "$(head -c 300 err.txt)"
  fi
}

finish() {
  echo "$passed passed, $failed failed"
  ((failed == 0))
}
