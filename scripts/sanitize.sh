#!/usr/bin/env bash
# Builds basin with AddressSanitizer + UndefinedBehaviorSanitizer (Debug, -DBASIN_SANITIZE=ON,
# in build-asan/) and runs the Catch tests under them: labels `unit` and `study`, i.e. all but
# the `statistical` and the `script` ones (tests/CMakeLists.txt sets the labels). Measured on
# 2 cores at -O1: unit 1.5 min, unit+study 4 min, with the script tests 8.5 min (kill_resume
# alone ~4 min) — the script tests run in the Release suite only. At -O0 the study tests hit
# ctest's 900 s timeout. Any ASan, LSan or UBSan report fails the run.
# Extra arguments go to ctest (e.g. `-R test_replay`). Incremental; called by scripts/test.sh.
#
# Leak detection needs ptrace; where it cannot work (under strace/gdb, or a container without
# ptrace) the script says so and runs with detect_leaks=0 instead of failing.
set -euo pipefail
# The whole script is one function, read before it runs: editing this file while it runs (a
# sanitizer run takes many minutes) cannot change what the running copy does.
main() {
cd "$(dirname "$0")/.."
dir=build-asan

# The tests the sanitizer build runs (a ctest label regex to exclude), and single tests too
# slow for it (a ctest -E regex; none so far).
skip_labels='statistical|script|reliability'
slow=''

fmt_secs() { printf '%dm%02ds' $(($1 / 60)) $(($1 % 60)); }

[[ ${BASIN_SKIP_SETUP:-0} == 1 ]] || bash scripts/setup.sh
mkdir -p "$dir"

# ---- Sanitizer options, exported before the build: Catch's test discovery runs the tests. ----
asan_options=detect_leaks=1:abort_on_error=1
probe="$dir/lsan_probe"
if [[ ! -x $probe ]]; then
  printf 'int main() { return 0; }\n' | "${CXX:-c++}" -x c++ -fsanitize=address - -o "$probe"
fi
if ! probe_out=$(ASAN_OPTIONS=detect_leaks=1 "$probe" 2>&1); then
  reason=$(grep -m1 -o 'LeakSanitizer does not work under ptrace.*' <<<"$probe_out" ||
    grep -m1 -o 'LeakSanitizer has encountered a fatal error.*' <<<"$probe_out" ||
    echo "leak probe failed: $(head -c 200 <<<"$probe_out")")
  echo "sanitize: NOTE: LeakSanitizer cannot run here ($reason);" \
    "running with detect_leaks=0 — leaks are NOT checked" >&2
  asan_options=detect_leaks=0:abort_on_error=1
fi
export ASAN_OPTIONS=$asan_options
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
echo "sanitize: ASAN_OPTIONS=$ASAN_OPTIONS UBSAN_OPTIONS=$UBSAN_OPTIONS"

# ---- Configure and build. ----
# Debug (assertions on, no NDEBUG) but -O1: at -O0 the Eigen/odeint tests run 10-50x slower
# under the sanitizers (two hit ctest's 900 s timeout); -O1 is what ASan's docs recommend.
# -g1 (line tables: every report's stack still has file:line) builds ~30% faster than -g.
# The benchmark is left out (-DBASIN_BENCH=OFF): no test runs it, and its instrumented kernels
# took about 3 of the build's 13 minutes.
configure=(-DCMAKE_BUILD_TYPE=Debug -DBASIN_SANITIZE=ON -DBASIN_BENCH=OFF
  "-DCMAKE_CXX_FLAGS_DEBUG=-g1 -O1")
if [[ ! -f $dir/CMakeCache.txt ]] && command -v ninja >/dev/null; then
  configure+=(-G Ninja)
fi
start=$SECONDS
cmake -S . -B "$dir" "${configure[@]}" >/dev/null
cmake --build "$dir" --parallel "$(nproc)"
build_secs=$((SECONDS - start))
echo "sanitize: build took $(fmt_secs $build_secs)"

# ---- Run the tests. ----
exclude=()
[[ -z $slow ]] || exclude=(-E "$slow")
rm -rf "$dir"/Testing/Temporary/LastTest*.log "$dir"/tests/scratch_*
start=$SECONDS
rc=0
(cd "$dir" && ctest --output-on-failure --timeout 900 -j "$(nproc)" -LE "$skip_labels" \
  "${exclude[@]}" "$@") || rc=$?
test_secs=$((SECONDS - start))
echo "sanitize: ctest took $(fmt_secs $test_secs)"

# A sanitizer report in a process whose failure a test expected (a script test that wants a
# non-zero exit) does not fail that test: look for reports in every test's output too (ctest's
# log, and the stdout/stderr files the script tests leave in their scratch directories).
pattern='ERROR: (AddressSanitizer|LeakSanitizer)|[0-9]+:[0-9]+: runtime error: '
found=$(grep -rlE "$pattern" "$dir"/Testing/Temporary/LastTest*.log "$dir"/tests/scratch_* \
  2>/dev/null || true)
if [[ -n $found ]]; then
  echo "sanitize: sanitizer reports found in:"
  while IFS= read -r f; do
    echo "  $f"
    grep -hE -A6 "$pattern" "$f" | head -40 | sed 's/^/    /'
  done <<<"$found"
  ((rc != 0)) || rc=1
fi
echo "sanitize: timing: build $(fmt_secs $build_secs), ctest $(fmt_secs $test_secs)"
return $rc
}
main "$@"
exit
