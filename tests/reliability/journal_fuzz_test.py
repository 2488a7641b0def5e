#!/usr/bin/env python3
"""Journal corruption fuzz (docs/MODEL.md#failure-behaviour): a journal (`.partial`) damaged
by seeded random single-byte flips, truncations at random offsets and appended records, then
`basin run --resume`d, either ends with a results file whose /samples are bit-identical to an
undisturbed run, or is refused with a message and leaves no results file. A damaged record is
never trusted: every flip or torn tail in the record area must also be reported on stderr.
Prints how many cases it tried and how each ended.

Usage: journal_fuzz_test.py BASIN_EXE SCRATCH_DIR   (FUZZ_SEED=N repeats another sequence)
"""
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import time

import h5py

basin, scratch = os.path.abspath(sys.argv[1]), sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
study = os.path.join(here, "..", "data", "studies", "tiny.toml")
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
os.chdir(scratch)
seed = int(os.environ.get("FUZZ_SEED", "9"))
rng = random.Random(seed)
print(f"fuzz cases drawn with FUZZ_SEED={seed}")
args = ["--samples", "500", "--quiet"]
passed = failed = 0


def ok(msg):
    global passed
    passed += 1
    print("PASS:", msg)


def bad(msg):
    global failed
    failed += 1
    print("FAIL:", msg)


def samples_of(path):
    with h5py.File(path, "r") as f:
        if f.attrs.get("complete") != 1:
            return None
        return {k: (v.dtype.str, v.shape, v[()].tobytes()) for k, v in f["samples"].items()}


def run(*extra):
    return subprocess.run([basin, "run", study, *args, *extra], capture_output=True, text=True)


if run("-o", "ref.h5", "--threads", "2").returncode != 0:
    bad("reference run failed")
    sys.exit(1)
ref = samples_of("ref.h5")


def header_of(path):
    with open(path, "rb") as f:
        h = f.read(48)
    stride, = struct.unpack_from("<I", h, 12)
    nc, nv = struct.unpack_from("<QQ", h, 32)
    return stride, (48 + nc + nv + 7) // 8 * 8


# A journal holding part of the study: the run is killed (SIGKILL) once about half its 1000
# rows are journaled. One thread, so that it is slow enough to be caught.
base = None
for attempt in range(5):
    for p in ("J.h5", "J.h5.partial"):
        if os.path.exists(p):
            os.remove(p)
    proc = subprocess.Popen([basin, "run", study, *args, "-o", "J.h5", "--threads", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while proc.poll() is None:
        if os.path.exists("J.h5.partial"):
            size = os.path.getsize("J.h5.partial")
            try:
                stride, off = header_of("J.h5.partial")
            except struct.error:
                continue
            if stride and (size - off) // stride >= 500:
                proc.send_signal(signal.SIGKILL)
                break
        time.sleep(0.002)
    proc.wait()
    if os.path.exists("J.h5.partial") and not os.path.exists("J.h5"):
        base = open("J.h5.partial", "rb").read()
        break
if base is None:
    bad("could not make a partial journal to damage")
    sys.exit(1)
stride, data_off = header_of("J.h5.partial")
rows = (len(base) - data_off) // stride
base = base[: data_off + rows * stride]  # whole records only
print(f"base journal: {rows} of 1000 records, {stride} bytes each, data at byte {data_off}")

cases = []
for _ in range(30):  # flips in the record area
    cases.append(("flip", rng.randrange(data_off, len(base))))
for _ in range(10):  # flips in the header (magic, sizes, seed, rows_total, config, version)
    cases.append(("flip", rng.randrange(0, data_off)))
for _ in range(3):  # flips in the checksum of a record
    cases.append(("flip", data_off + rng.randrange(rows) * stride + stride - 1 - rng.randrange(8)))
for _ in range(12):
    cases.append(("truncate", rng.randrange(0, len(base))))
cases += [("append_copy", 0), ("append_garbage", stride), ("append_garbage", stride // 2)]

counts = {"identical": 0, "identical_warned": 0, "refused": 0}
for kind, where in cases:
    for p in ("X.h5", "X.h5.partial"):
        if os.path.exists(p):
            os.remove(p)
    data = bytearray(base)
    if kind == "flip":
        data[where] ^= 1 << rng.randrange(8)
    elif kind == "truncate":
        del data[where:]
    elif kind == "append_copy":
        data += data[len(data) - stride :]  # the last record again, checksum and all
    else:
        data += bytes(rng.randrange(256) for _ in range(where))
    with open("X.h5.partial", "wb") as f:
        f.write(data)
    r = run("-o", "X.h5", "--resume", "--threads", "2")
    what = f"{kind} at byte {where}" if kind in ("flip", "truncate") else f"{kind} ({where} B)"
    in_records = kind == "flip" and where >= data_off
    torn = kind == "truncate" and where > data_off and (where - data_off) % stride != 0
    must_warn = in_records or torn or kind.startswith("append")
    if r.returncode < 0 or r.returncode not in (0, 2, 3):
        bad(f"{what}: exit {r.returncode}; stderr: {r.stderr[:300]}")
    elif r.returncode == 0:
        s = samples_of("X.h5") if os.path.exists("X.h5") else None
        warned = "warning" in r.stderr
        if s != ref:
            bad(f"{what}: resumed into a file that differs from the reference (DATA LOSS)")
        elif must_warn and not warned:
            bad(f"{what}: damaged records were dropped without telling the user")
        else:
            counts["identical_warned" if warned else "identical"] += 1
    else:
        if os.path.exists("X.h5") or not r.stderr.strip():
            bad(f"{what}: exit {r.returncode} but a results file exists or no message")
        else:
            counts["refused"] += 1

n = len(cases)
print(f"{n} damaged journals tried: {counts['identical'] + counts['identical_warned']} resumed "
      f"bit-identical to the reference ({counts['identical_warned']} of them with a warning "
      f"about the damage), {counts['refused']} refused with a message, "
      f"{n - sum(counts.values())} lost data or crashed")
if sum(counts.values()) == n:
    ok(f"none of the {n} damaged journals produced a wrong complete file or a crash")
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
