"""Shared by tests/python/*_test.py: the arguments ctest passes (BASIN_EXE SCRATCH_DIR), the
package of this build (build/python: the sources linked, with basin._core), checks, running."""

import os
import shutil
import subprocess
import sys

PASSED = 0
FAILED = 0


def setup():
    """(basin executable, fresh scratch dir, source dir); puts the build's package first on
    sys.path, so `import basin` gets this tree's package with its compiled extension."""
    if len(sys.argv) != 3:
        print(f"usage: {os.path.basename(sys.argv[0])} BASIN_EXE SCRATCH_DIR")
        sys.exit(2)
    exe, scratch = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    src = os.environ.get("BASIN_SOURCE_DIR") or os.path.abspath(
        os.path.join(os.path.dirname(__file__), "..", ".."))
    build_py = os.path.join(os.path.dirname(exe), "python")
    sys.dont_write_bytecode = True
    sys.path.insert(0, build_py if os.path.isdir(os.path.join(build_py, "basin"))
                    else os.path.join(src, "python"))
    if os.path.isdir(scratch):
        shutil.rmtree(scratch)
    os.makedirs(scratch)
    return exe, scratch, src


def check(ok, what):
    global PASSED, FAILED
    if ok:
        PASSED += 1
    else:
        FAILED += 1
        print("FAIL:", what, flush=True)
    return ok


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def finish():
    print(f"{PASSED} passed, {FAILED} failed")
    sys.exit(1 if FAILED else 0)
