#!/usr/bin/env python3
"""Damaged results files (docs/MODEL.md#failure-behaviour): every dataset of a results file
deleted, and cut to half its rows, in turn; every root attribute the readers need and every
/summary attribute deleted; and each such file given to every reading command (inspect,
inspect --json, replay, check, compare). A damage to /samples, /diagnostics or the root
attributes is exit 3 with a message naming what is damaged, from every command. A damaged
table column (/sweep, /equilibria, /attractors) or /summary attribute is, for each command,
either exit 3 naming it or its table, or changes nothing the command prints (the command does
not read it). No command ever crashes (a signal), and none says "reproduced" for a file it
could not read whole. Files damaged below the HDF5 structure (cut short, flipped bytes) never
crash a command either.

Usage: damaged_results_test.py BASIN_EXE SCRATCH_DIR
"""
import os
import shutil
import subprocess
import sys

import h5py

basin, scratch = os.path.abspath(sys.argv[1]), sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
study = os.path.join(here, "..", "data", "studies", "tiny.toml")
shutil.rmtree(scratch, ignore_errors=True)
os.makedirs(scratch)
os.chdir(scratch)
passed = failed = 0
tried = 0


def ok(msg):
    global passed
    passed += 1
    print("PASS:", msg)


def bad(msg):
    global failed
    failed += 1
    print("FAIL:", msg)


def sh(*cmd):
    return subprocess.run([basin, *cmd], capture_output=True, text=True)


if sh("run", study, "-o", "ref.h5", "--quiet").returncode != 0:
    bad("reference run failed")
    sys.exit(1)
shutil.copy("ref.h5", "base.h5")  # the baseline of compare (the same samples: a warning, fine)

with h5py.File("ref.h5", "r") as f:
    datasets = []
    f.visititems(lambda name, obj: datasets.append(name) if isinstance(obj, h5py.Dataset) else None)
    summary_attrs = sorted(f["summary"].attrs.keys())

samples_like = [d for d in datasets if d.startswith(("samples/", "diagnostics/"))]
tables = [d for d in datasets if d.startswith(("sweep/", "equilibria/", "attractors/"))]
readers = {
    "inspect": lambda p: sh("inspect", p),
    "inspect --json": lambda p: sh("inspect", p, "--json"),
    "replay": lambda p: sh("replay", p, "0"),
    "check": lambda p: sh("check", p),
    "compare": lambda p: sh("compare", p, "base.h5"),
}


def damaged(kind, target):
    shutil.copy("ref.h5", "bad.h5")
    with h5py.File("bad.h5", "r+") as f:
        if kind == "delete":
            del f[target]
        elif kind == "truncate":
            data = f[target][()]
            attrs = dict(f[target].attrs)
            del f[target]
            d = f.create_dataset(target, data=data[: len(data) // 2])
            for k, v in attrs.items():
                d.attrs[k] = v
        elif kind == "root_attr":
            del f.attrs[target]
        elif kind == "summary_attr":
            del f["summary"].attrs[target]
    return "bad.h5"


shutil.copy("ref.h5", "bad.h5")
undamaged = {n: (r.returncode, r.stdout) for n, r in ((n, f("bad.h5")) for n, f in readers.items())}


def expect(kind, target, names, strict_readers):
    """strict_readers must exit 3 naming `names`; the others exit 3 naming them or print what
    they print for the undamaged file; no reader may crash."""
    global tried
    path = damaged(kind, target)
    for rname, reader in readers.items():
        tried += 1
        r = reader(path)
        what = f"{kind} {target}, {rname}"
        if r.returncode < 0 or r.returncode > 3:
            bad(f"{what}: exit {r.returncode} (crash); stderr: {r.stderr[:200]}")
        elif rname not in strict_readers and (r.returncode, r.stdout) == undamaged[rname]:
            continue
        elif rname not in strict_readers and r.returncode == 3 and any(n in r.stderr for n in names):
            continue
        elif rname not in strict_readers:
            bad(f"{what}: exit {r.returncode}, and neither names the damage nor prints what it "
                f"prints for the undamaged file; stderr: {r.stderr[:200]}")
        else:
            if r.returncode != 3:
                bad(f"{what}: exit {r.returncode}, expected 3; stderr: {r.stderr[:200]}")
            elif not any(n in r.stderr for n in names):
                bad(f"{what}: exit 3 but the message names none of {names}: {r.stderr[:200]}")
            elif "reproduced" in r.stdout:
                bad(f"{what}: says reproduced")
            else:
                continue
        return
    ok(f"{kind} {target}: " + ", ".join(
        f"{n} exit 3" if n in strict_readers else f"{n} no crash" for n in readers))


for d in samples_like:
    for kind in ("delete", "truncate"):
        expect(kind, d, ["/" + d], set(readers))
for d in tables:
    # A cut column is caught by every reader (the columns of a table differ in length); a
    # deleted one by the readers that need it.
    expect("delete", d, ["/" + d], set())
    expect("truncate", d, ["/" + d, "/" + d.split("/")[0]], set(readers))
for a in ("format_version", "config", "seed", "n_samples", "complete", "engine_version"):
    expect("root_attr", a, [a], set(readers))
for a in summary_attrs:
    expect("summary_attr", a, [a], set())

# Byte-level damage below the HDF5 structure (a file cut short, flipped bytes): seeded, and
# only required not to crash (HDF5 does not checksum every byte, so a flipped value may read).
import random

rng = random.Random(11)
data = open("ref.h5", "rb").read()
crashes = 0
for k in range(40):
    d = bytearray(data)
    if k < 15:
        del d[rng.randrange(len(d)) :]
        kind = "cut"
    else:
        for _ in range(4):
            d[rng.randrange(len(d))] ^= 1 << rng.randrange(8)
        kind = "flips"
    with open("bytes.h5", "wb") as f:
        f.write(d)
    for cmd in (["inspect", "bytes.h5"], ["replay", "bytes.h5", "3"], ["check", "bytes.h5"]):
        tried += 1
        r = sh(*cmd)
        if r.returncode < 0 or r.returncode > 3:
            crashes += 1
            bad(f"byte damage {k} ({kind}), {cmd[0]}: exit {r.returncode}; {r.stderr[:200]}")
        elif kind == "cut" and r.returncode == 0 and "reproduced" in r.stdout:
            crashes += 1
            bad(f"byte damage {k} (cut), replay says reproduced")
if crashes == 0:
    ok("40 byte-damaged files (15 cut short, 25 with flipped bytes) x 3 commands: no crash")

print(f"{tried} command runs on damaged files: {failed} crashed or misreported")
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
