"""Bit-identity of the engine against reference files (data/reference/README.md).

Each data/reference/NAME.toml was run once and its results file NAME.h5 kept. This test runs
every such study again with the current engine, on 2 threads, and compares the new file with
the reference: every dataset of /samples, /equilibria, /attractors, /sweep and /basin_maps
byte for byte (same dtype, same shape, same bytes), and every attribute except the ones that
say when and by which build the file was made. A refactoring that changes a single bit of a
single run fails here, naming the study, the dataset and the first differing row.

Usage (ctest passes both): reference_identity_test.py BASIN_EXE SCRATCH_DIR
Prints "N passed, M failed" and exits 1 if anything failed.
"""

import glob
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

# Attributes that legitimately differ between two runs of one study.
VOLATILE_ATTRS = {"created_utc", "engine_version", "command_line"}
# Groups whose content depends on wall-clock time, not on the physics.
VOLATILE_GROUPS = {"diagnostics"}

passed = 0
failed = 0


def check(cond, what):
    global passed, failed
    if cond:
        passed += 1
    else:
        failed += 1
        print("FAIL:", what)


# Dimension-scale attributes hold object references (file addresses): compared by the names
# of the objects they point to.
REFERENCE_ATTRS = {"DIMENSION_LIST", "REFERENCE_LIST"}


def resolve_refs(f, key, value):
    """The names a DIMENSION_LIST or REFERENCE_LIST attribute points to, as a plain string."""
    if key == "DIMENSION_LIST":
        return repr([[f[r].name for r in dim] for dim in value])
    return repr(sorted((f[row[0]].name, int(row[1])) for row in value))


def collect(f):
    """Every dataset and attribute of a file, by path, skipping the volatile ones."""
    items = {}

    def visit(name, obj):
        if name.split("/")[0] in VOLATILE_GROUPS:
            return
        if isinstance(obj, h5py.Dataset):
            items["D " + name] = obj
        for k in obj.attrs.keys():
            v = obj.attrs[k]
            items["A " + name + "@" + k] = resolve_refs(f, k, v) if k in REFERENCE_ATTRS else v

    for k, v in f.attrs.items():
        if k not in VOLATILE_ATTRS:
            items["A /@" + k] = v
    f.visititems(visit)
    return items


def same_dataset(a, b):
    if a.dtype != b.dtype or a.shape != b.shape:
        return False, f"dtype/shape {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
    x, y = a[()], b[()]
    if isinstance(x, np.ndarray) and x.dtype == object:  # strings (the labels of a scale)
        return x.tolist() == y.tolist(), f"{x.tolist()} vs {y.tolist()}"
    if isinstance(x, np.ndarray):
        if x.tobytes() == y.tobytes():
            return True, ""
        xa = x.reshape(x.shape[0], -1) if x.ndim else x.reshape(1, 1)
        ya = y.reshape(y.shape[0], -1) if y.ndim else y.reshape(1, 1)
        for i in range(xa.shape[0]):
            if xa[i].tobytes() != ya[i].tobytes():
                return False, f"first differing row {i}: {xa[i]} vs {ya[i]}"
    return x == y, f"{x!r} vs {y!r}"


def same_attr(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) == type(b) and (a == b or (a != a and b != b))


def main():
    exe, scratch = sys.argv[1], sys.argv[2]
    src = os.environ.get("BASIN_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
    shutil.rmtree(scratch, ignore_errors=True)
    os.makedirs(scratch)
    studies = sorted(glob.glob(os.path.join(src, "data", "reference", "*.toml")))
    check(len(studies) >= 6, f"reference studies found: {len(studies)}")
    for study in studies:
        name = os.path.splitext(os.path.basename(study))[0]
        ref_path = os.path.join(os.path.dirname(study), name + ".h5")
        out = os.path.join(scratch, name + ".h5")
        r = subprocess.run([exe, "run", study, "-o", out, "--threads", "2", "--quiet"],
                           capture_output=True, text=True)
        check(r.returncode == 0, f"{name}: basin run exit {r.returncode}: {r.stderr.strip()}")
        if r.returncode != 0:
            continue
        with h5py.File(ref_path, "r") as fr, h5py.File(out, "r") as fn:
            ref, new = collect(fr), collect(fn)
            missing = sorted(set(ref) - set(new))
            extra = sorted(set(new) - set(ref))
            check(not missing, f"{name}: missing in the new file: {missing[:5]}")
            check(not extra, f"{name}: not in the reference: {extra[:5]}")
            n_same = 0
            for key in sorted(set(ref) & set(new)):
                if key.startswith("D "):
                    ok, why = same_dataset(ref[key], new[key])
                else:
                    ok, why = same_attr(ref[key], new[key]), f"{ref[key]!r} vs {new[key]!r}"
                check(ok, f"{name}: {key[2:]} differs: {why}")
                n_same += ok
            n_rows = fr["samples/outcome"].shape[0]
            print(f"{name}: {n_same} datasets and attributes identical, {n_rows} runs")
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


main()
