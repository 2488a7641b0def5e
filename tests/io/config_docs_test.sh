#!/usr/bin/env bash
# The README's key table is the config schema's (io/config_schema.hpp): `basin validate --keys`
# prints it, and README.md must hold exactly that between its markers; every section of the
# schema is one of docs/MODEL.md's sections table. A key added to, removed from or changed in
# the schema without the docs fails here.
set -u
basin=$1
scratch=$2
src=${BASIN_SOURCE_DIR:?}
mkdir -p "$scratch" && cd "$scratch" || exit 1
fail=0
"$basin" validate --keys >keys.md || { echo "FAIL: validate --keys exited $?"; exit 1; }
sed -n '/<!-- keys:begin/,/<!-- keys:end -->/p' "$src/README.md" | sed '1d;$d' >readme.md
if ! diff -u readme.md keys.md >diff.txt; then
  echo "FAIL: README.md's key table differs from basin validate --keys (regenerate it):"
  head -40 diff.txt
  fail=1
fi
[ -s keys.md ] || { echo "FAIL: the key table is empty"; fail=1; }
for section in $(grep -o '^| `[a-z_]*\.' keys.md | sed 's/^| `//; s/\.$//' | sort -u); do
  grep -q "^| \`\[$section\]\`" "$src/docs/MODEL.md" ||
    { echo "FAIL: section [$section] is not in docs/MODEL.md's sections table"; fail=1; }
done
if ((fail == 0)); then echo "config_docs_test: passed"; fi
exit $fail
