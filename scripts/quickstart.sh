#!/usr/bin/env bash
# The README's first command: install what is missing, build, run the quickstart study and
# print its summary. Results go to results/quickstart.h5 (replaced on every call).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
./build/basin run studies/quickstart.toml --overwrite
