#!/usr/bin/env bash
# The README's second command: install what is missing, build, and run the whole test suite.
# Extra arguments go to ctest (e.g. `-L statistical` for the statistical regression tests).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
cd build
ctest --output-on-failure --timeout 900 -j "$(nproc)" "$@"
