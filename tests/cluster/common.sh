# Shared by the cluster tests (tests/cluster/): sourced, not run.
#
#   same_results A.h5 B.h5   passes when /samples of both files are byte-identical (dtype,
#                            shape, raw bytes) and every other dataset and attribute is equal,
#                            except /diagnostics (wall times) and the root attributes
#                            created_utc and command_line (the command that wrote the file);
#                            prints what differs to stderr.
#   require_mpi BASIN_EXE    exits 77 (ctest: skipped), saying why, unless mpirun exists and
#                            BASIN_EXE was built with MPI; then lets Open MPI run as root
py=/usr/bin/python3

require_mpi() {
  if ! command -v mpirun >/dev/null; then
    echo "SKIP: no mpirun on this machine (install openmpi-bin, scripts/setup.sh)"
    exit 77
  fi
  # (Not `ldd | grep -q`: with pipefail, grep -q ending first makes ldd die of SIGPIPE.)
  local libs
  libs=$(ldd "$1" 2>/dev/null)
  if [[ $libs != *libmpi* ]]; then
    echo "SKIP: $1 was built without MPI (BASIN_MPI=OFF or no MPI found by CMake)"
    exit 77
  fi
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
}

same_results() {
  "$py" - "$1" "$2" <<'PYEOF'
import sys
import h5py
import numpy as np

a_path, b_path = sys.argv[1], sys.argv[2]
bad = []

def same_value(x, y):
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        x, y = np.asarray(x), np.asarray(y)
        return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    return type(x) == type(y) and x == y

# Dimension-scale attributes hold object references, which differ between files: compare the
# names they point to.
REFERENCE_ATTRS = {"DIMENSION_LIST", "REFERENCE_LIST"}

def resolve_refs(f, key, value):
    if key == "DIMENSION_LIST":
        return repr([[f[r].name for r in dim] for dim in value])
    return repr(sorted((f[row[0]].name, int(row[1])) for row in value))

def walk(a, b, where):
    for k in sorted(set(a.attrs) | set(b.attrs)):
        if where == "/" and k in ("created_utc", "command_line"):
            continue
        if k not in a.attrs or k not in b.attrs:
            bad.append(f"{where} attribute {k}: only in one file")
        elif k in REFERENCE_ATTRS:
            if resolve_refs(a.file, k, a.attrs[k]) != resolve_refs(b.file, k, b.attrs[k]):
                bad.append(f"{where} attribute {k}: the scales differ")
        elif not same_value(a.attrs[k], b.attrs[k]):
            bad.append(f"{where} attribute {k}: {str(a.attrs[k])[:60]!r} vs {str(b.attrs[k])[:60]!r}")
    if isinstance(a, h5py.Datatype):  # a committed type (/outcome_t)
        if not isinstance(b, h5py.Datatype) or a.dtype != b.dtype:
            bad.append(f"{where}: committed types differ")
        return
    if isinstance(a, h5py.Dataset):
        if a.dtype != b.dtype or a.shape != b.shape:
            bad.append(f"{where}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}")
        elif a.dtype.kind == "O":  # variable-length strings: compare the values, not pointers
            if a[()].tolist() != b[()].tolist():
                bad.append(f"{where}: values differ")
        elif a[()].tobytes() != b[()].tobytes():
            bad.append(f"{where}: values differ")
        return
    names_a, names_b = set(a.keys()), set(b.keys())
    for k in sorted(names_a ^ names_b):
        bad.append(f"{where.rstrip('/')}/{k}: only in one file")
    for k in sorted(names_a & names_b):
        path = f"{where.rstrip('/')}/{k}"
        if path == "/diagnostics":
            continue
        walk(a[k], b[k], path)

with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
    for f, p in ((a, a_path), (b, b_path)):
        if int(f.attrs["complete"]) != 1:
            bad.append(f"{p}: complete != 1")
    if "samples" not in a or not list(a["samples"].keys()):
        bad.append("no /samples datasets")
    walk(a, b, "/")
for m in bad[:20]:
    print("  " + m, file=sys.stderr)
sys.exit(1 if bad else 0)
PYEOF
}
