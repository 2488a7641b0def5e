# Shared by the reliability tests (tests/reliability/*_test.sh): sourced, not run. Sets up the
# harness (tests/support/harness.sh), makes $basin absolute, and provides:
#
#   same_samples A.h5 B.h5   exit 0 iff both files are complete and every dataset of /samples
#                            is identical (dtype, shape and raw bytes)
#   journal_rows FILE        prints the whole records a journal (.partial) holds, from the
#                            header layout of engine/io/journal.hpp (0 if it has no header yet)
#   wait_rows FILE N [SECS]  waits until journal FILE holds at least N records (default 20 s)
#   no_crash RC              exit 0 iff RC is a code basin gives (0..3, 130, 143), not a signal
#
# Usage of a test: NAME_test.sh BASIN_EXE SCRATCH_DIR
basin=${1:?usage: $(basename "$0") BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: $(basename "$0") BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
studies="$here/../data/studies"
py=/usr/bin/python3
source "$here/../support/harness.sh"
enter_scratch "$scratch"

same_samples() {
  "$py" - "$1" "$2" <<'PYEOF'
import sys
import h5py
import numpy as np
a, b = (h5py.File(p, "r") for p in sys.argv[1:3])
for f in (a, b):
    if f.attrs.get("complete") != 1:
        sys.exit(f"{f.filename}: not complete")
ka, kb = sorted(a["samples"].keys()), sorted(b["samples"].keys())
if ka != kb:
    sys.exit(f"/samples differ in their datasets: {ka} vs {kb}")
for k in ka:
    x, y = a["samples"][k][()], b["samples"][k][()]
    if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
        sys.exit(f"/samples/{k} differs")
PYEOF
}

journal_rows() {
  "$py" - "$1" <<'PYEOF'
import os, struct, sys
try:
    with open(sys.argv[1], "rb") as f:
        h = f.read(48)
    size = os.path.getsize(sys.argv[1])
except OSError:
    print(0); sys.exit()
if len(h) < 48:
    print(0); sys.exit()
stride, = struct.unpack_from("<I", h, 12)
nc, nv = struct.unpack_from("<QQ", h, 32)
off = (48 + nc + nv + 7) // 8 * 8
print(max(0, (size - off) // stride) if stride else 0)
PYEOF
}

wait_rows() {
  local f=$1 n=$2 secs=${3:-20} i
  for ((i = 0; i < secs * 50; i++)); do
    (($(journal_rows "$f") >= n)) && return 0
    sleep 0.02
  done
  return 1
}

no_crash() {
  case $1 in 0 | 1 | 2 | 3 | 130 | 143) return 0 ;; *) return 1 ;; esac
}
