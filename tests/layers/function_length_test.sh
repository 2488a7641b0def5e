#!/usr/bin/env bash
# No function in engine/ is longer than 100 lines, from the first line of its signature to its
# closing brace (scripts/function_lengths.py). Part (a) measures engine/ and fails naming every
# offender; nothing is exempt (a long function is split into named steps). Part (b) checks the
# measuring script itself on a planted file whose functions' lengths are known: a 101-line
# function is caught and a 100-line one is not, a long member defined inside a class is caught
# under the class's name, a lambda counts as part of its enclosing function, and namespaces,
# classes, tables, comments and strings are not functions.
#
# Usage (ctest passes both): function_length_test.sh BASIN_EXE SCRATCH_DIR
set -u
source "$(dirname "$0")/../support/harness.sh"
enter_scratch "$2"
src="${BASIN_SOURCE_DIR:?BASIN_SOURCE_DIR is not set}"
lengths=(/usr/bin/python3 -I "$src/scripts/function_lengths.py")

# ---- (a) engine/ --------------------------------------------------------------------------------
(cd "$src" && "${lengths[@]}" --limit 100 engine) >engine.txt 2>engine_err.txt
rc=$?
if ((rc > 1)); then
  bad "function_lengths.py failed on engine/ (exit $rc): $(head -c 300 engine_err.txt)"
elif ((rc == 0)) && [[ ! -s engine.txt ]]; then
  ok "no function in engine/ is longer than 100 lines"
else
  bad "functions in engine/ longer than 100 lines; split them into named steps:"
  sed 's/^ */  /' engine.txt
fi

# ---- (b) the script on planted input -----------------------------------------------------------
planted=planted.cpp
: >"$planted"
line=0
expected=()  # what --list must print, as "LENGTH planted.cpp:LINE NAME"

put() {  # appends lines to the planted file
  printf '%s\n' "$@" >>"$planted"
  line=$((line + $#))
}

filler() {  # appends N lines of a body: code, blank and comment lines, braces in literals
  local k
  for ((k = 0; k < $1; k++)); do
    case $((k % 5)) in
      0) put "  x += 1;" ;;
      1) put "" ;;
      2) put "  // a comment with a brace { that opens nothing" ;;
      3) put "  s += \"}\";  // a string with a brace" ;;
      4) put "  c = '{';" ;;
    esac
  done
}

# function NAME LENGTH SIGNATURE-LINE...: a function of LENGTH lines in all, its signature lines
# first, then filler, then its closing brace.
function_of() {
  local name=$1 length=$2
  shift 2
  expected+=("$length $planted:$((line + 1)) $name")
  put "$@"
  filler $((length - $# - 1))
  put "}"
}

put "// Planted functions of known lengths for function_length_test.sh." "" \
  "#include <string>" "#define BRACE {" "namespace planted {" "namespace {" ""
function_of f101 101 "int f101() {"
put ""
function_of f100 100 "int f100() {"
put ""
# A class: its long inline member is caught under the class's name; the class is no function.
put "class Long {" " public:"
put "  explicit Long(int a) : a_(a) {}"
expected+=("1 $planted:$line Long::Long")
start=$((line + 1))
put "  int member() const {"
filler 103
put "  }"
expected+=("105 $planted:$start Long::member")
put "  int other(int a) const;" " private:" "  int a_;" "  int b_[2];" "};" ""
# Out of class: a member, then a constructor whose initialiser list has a braced member.
function_of Long::other 20 "int Long::other(int a) const {"
put ""
function_of Long::Long 12 "Long::Long(int a, int b)" "    : a_(a), b_{a, b} {"
put ""
# A template with its signature over three lines, and an operator().
function_of twice 30 "template <class T>" "T twice(T x," "        T y) {"
put ""
put "struct Functor {"
start=$((line + 1))
put "  int operator()(int x) const {"
filler 40
put "  }"
expected+=("42 $planted:$start Functor::operator()")
put "};" ""
# A short function holding a long lambda: one function of 95 lines, the lambda not counted
# on its own; and a long one (110 lines) holding a 105-line lambda, caught once.
for spec in "short_with_lambda 95 80" "long_with_lambda 110 105"; do
  read -r name length lambda <<<"$spec"
  expected+=("$length $planted:$((line + 1)) $name")
  put "int $name() {" "  int x = 0;" "  const auto step = [&](int k) {"
  filler $((lambda - 2))
  put "  };" "  x += step(1);"
  filler $((length - lambda - 5))
  put "  return x;" "}" ""
done
# A raw string with braces inside a function.
function_of raw 8 "std::string raw() {" '  return R"x(} { }} )" {)x";'
put ""
# Not functions: a table of 120 lines, a long struct of data members, an enum.
put "const int kTable[] = {"
for ((k = 0; k < 118; k++)); do put "    $k,"; done
put "};" "" "struct Data {"
for ((k = 0; k < 110; k++)); do put "  int field_$k = $k;"; done
put "};" "" "enum class Colour { red, green };" "" "}  // namespace" "}  // namespace planted"

"${lengths[@]}" --list "$planted" >list.txt 2>list_err.txt
rc=$?
check "--list exits 1 when a function is over the limit" test "$rc" -eq 1
if diff <(printf '%s\n' "${expected[@]}" | sort) <(sed 's/^ *//' list.txt | sort) >list.diff; then
  ok "--list finds each planted function once, with its length, first line and name"
else
  bad "--list on the planted file differs from the expected functions (< expected, > found):"
  cat list.diff
fi

"${lengths[@]}" "$planted" >over.txt 2>&1
rc=$?
check "the default limit (100) exits 1" test "$rc" -eq 1
found=$(awk '{print $3}' over.txt | sort | tr '\n' ' ')
check "the default limit catches f101, Long::member and long_with_lambda only (got: $found)" \
  test "$found" = "Long::member f101 long_with_lambda "

"${lengths[@]}" --limit 110 "$planted" >limit.txt 2>&1
rc=$?
check "--limit 110 lets every planted function pass (exit $rc, $(wc -l <limit.txt) lines)" \
  test "$rc" -eq 0 -a ! -s limit.txt

"${lengths[@]}" no_such_dir >missing.txt 2>&1
rc=$?
check "a missing path is a usage error (exit $rc)" test "$rc" -eq 2
finish
