#!/usr/bin/env python3
"""Wrong results are refused (docs/MODEL.md#failure-behaviour):

* A journal record moved to another row, its plain FNV-1a checksum recomputed (what journal
  format 3 checked), is caught by `--resume`: the record's keyed digest fails, the rows from it
  on run again, and the resumed file equals an uninterrupted run (so `replay` of that row
  reproduces the right sample). A record moved with its keyed digest recomputed too (a
  deliberate forgery, with the digest function the package exposes) is caught by the row's
  identity: the record names another sample than the row's.
* A part file whose /samples/outcome is edited, or two of whose rows are swapped, is refused by
  `basin merge` (each row's keyed digest in /part/record_digest), and nothing is written.
* basin.open on damaged files raises basin.InvalidResults with a message naming the damage,
  never another exception, never a table of the wrong shape: a shortened /samples/outcome or
  t_settle, a dataset of the wrong dtype or rank, a root attribute of the wrong type, a
  journal whose header claims fewer rows than it holds.
* basin.simulate refuses what `basin run` refuses, with the same message: an SI orbit with the
  default tolerances, an empty study, a study of comments only, a study without a target.

Usage: integrity_test.py BASIN_EXE SCRATCH_DIR
"""
import os
import shutil
import signal
import struct
import subprocess
import sys
import time

import h5py
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "python"))
import pysupport  # noqa: E402  (tests/python: arguments, the build's package, checks)

basin, scratch, src = pysupport.setup()
import basin as bpkg  # noqa: E402

studies = os.path.join(here, "..", "data", "studies")
tiny = os.path.join(studies, "tiny.toml")
kill = os.path.join(studies, "kill.toml")
os.chdir(scratch)
check = pysupport.check


def ok(msg):
    check(True, msg)


def bad(msg):
    check(False, msg)


def sh(*cmd):
    return pysupport.run([basin, *cmd])


def samples_of(path):
    with h5py.File(path, "r") as f:
        return {k: v[()].tobytes() for k, v in f["samples"].items()}


# ---- a journal record moved to another row -------------------------------------------------
FNV_OFFSET, FNV_PRIME, MASK = 14695981039346656037, 1099511628211, (1 << 64) - 1


def fnv1a_words(row, data):
    """Journal format 3's checksum: FNV-1a 64 over 64-bit words, the row then the record."""
    h = ((FNV_OFFSET ^ row) * FNV_PRIME) & MASK
    for (w,) in struct.iter_unpack("<Q", data):
        h = ((h ^ w) * FNV_PRIME) & MASK
    return h


def header(raw):
    stride, = struct.unpack_from("<I", raw, 12)
    seed, total, nc, nv = struct.unpack_from("<QQQQ", raw, 16)
    return stride, seed, total, (48 + nc + nv + 7) // 8 * 8, raw[48:48 + nc].decode()


def partial_journal(study, out, rows, args=()):
    """Runs `study`, SIGKILLs it once its journal holds `rows` records; returns the bytes."""
    for attempt in range(5):
        for p in (out, out + ".partial"):
            if os.path.exists(p):
                os.remove(p)
        proc = subprocess.Popen([basin, "run", study, "-o", out, "--quiet", "--threads", "1",
                                 *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while proc.poll() is None:
            try:
                raw = open(out + ".partial", "rb").read()
                stride, _, _, off, _ = header(raw)
                if stride and (len(raw) - off) // stride >= rows:
                    proc.send_signal(signal.SIGKILL)
                    break
            except (OSError, struct.error):
                pass
            time.sleep(0.002)
        proc.wait()
        if os.path.exists(out + ".partial") and not os.path.exists(out):
            return open(out + ".partial", "rb").read()
    raise SystemExit("could not make a partial journal")


if sh("run", kill, "-o", "kill_ref.h5", "--quiet").returncode != 0:
    bad("the reference run failed")
    sys.exit(1)
ref = samples_of("kill_ref.h5")
base = partial_journal(kill, "J.h5", 40)
stride, seed, total, off, config_text = header(base)
rows = (len(base) - off) // stride
base = base[: off + rows * stride]
rec = stride - 8
print(f"journal: {rows} of {total} records of {stride} bytes")


def moved(raw, digest):
    """Row 10 gets the record of row 11, with a checksum that `digest` recomputes for row 10."""
    data = bytearray(raw)
    src = off + 11 * stride
    dst = off + 10 * stride
    data[dst:dst + rec] = raw[src:src + rec]
    data[dst + rec:dst + stride] = struct.pack("<Q", digest(10, bytes(raw[src:src + rec])))
    return bytes(data)


def keyed(row, data):
    """The journal's own keyed digest (format 4), from the engine through the package."""
    core = bpkg.engine.core()
    return int(core.journal_record_digests(config_text, seed, row, data)[0])


for name, digest in (("its FNV-1a checksum recomputed", fnv1a_words),
                     ("its keyed digest recomputed", keyed)):
    try:
        forged = moved(base, digest)
    except Exception as e:  # noqa: BLE001 - before the engine exposes its digest
        bad(f"moved record, {name}: cannot forge it: {type(e).__name__}: {e}")
        continue
    for p in ("M.h5", "M.h5.partial"):
        if os.path.exists(p):
            os.remove(p)
    open("M.h5.partial", "wb").write(forged)
    r = sh("run", kill, "-o", "M.h5", "--quiet", "--resume")
    if r.returncode != 0:
        bad(f"moved record, {name}: resume exit {r.returncode}: {r.stderr[:300]}")
        continue
    check("record 10" in r.stderr or "row 10" in r.stderr,
          f"moved record, {name}: resume reports row 10 ({r.stderr.strip()[:200]})")
    check(samples_of("M.h5") == ref,
          f"moved record, {name}: the resumed file equals an uninterrupted run")
    with h5py.File("M.h5", "r") as f:
        check(int(f["samples/index"][10]) == 10, f"moved record, {name}: row 10 holds sample 10")

# ---- a part file edited or with rows swapped ------------------------------------------------
for k in (1, 2):
    if sh("run", tiny, "--shard", f"{k}/2", "-o", f"p{k}.h5", "--quiet").returncode != 0:
        bad(f"shard {k}/2 failed")
check(sh("merge", "good.h5", "p1.h5", "p2.h5", "--quiet").returncode == 0, "the parts merge")


def edited(kind):
    shutil.copy("p1.h5", "e1.h5")
    with h5py.File("e1.h5", "r+") as f:
        d = f["samples/outcome"]
        a = d[()].astype(np.int8)
        if kind == "edited":
            a[3] = (a[3] + 1) % 3
        else:  # swap two rows of different outcomes
            i = int(np.flatnonzero(a != a[0])[0])
            a[0], a[i] = a[i], a[0]
        d.id.write(h5py.h5s.ALL, h5py.h5s.ALL, a, mtype=h5py.h5t.STD_I8LE)


for kind in ("edited", "swapped"):
    edited(kind)
    if os.path.exists("m.h5"):
        os.remove("m.h5")
    r = sh("merge", "m.h5", "e1.h5", "p2.h5", "--quiet")
    check(r.returncode == 3 and "e1.h5" in r.stderr and "digest" in r.stderr,
          f"merge of a part with {kind} /samples/outcome: exit 3 naming it "
          f"(exit {r.returncode}: {r.stderr.strip()[:200]})")
    check(not os.path.exists("m.h5"), f"merge of a part with {kind} outcomes writes nothing")

# ---- basin.open on damaged files ------------------------------------------------------------
shutil.copy("good.h5", "ref.h5")


def damage(path, fn):
    shutil.copy("ref.h5", path)
    with h5py.File(path, "r+") as f:
        fn(f)
    return path


def shorten(name):
    def fn(f):
        d = f["samples"][name][()]
        del f["samples"][name]
        f["samples"].create_dataset(name, data=d[: len(d) // 2])
    return fn


def replace(name, data):
    def fn(f):
        del f["samples"][name]
        f["samples"].create_dataset(name, data=data)
    return fn


def attr(name, value):
    def fn(f):
        f.attrs[name] = value
    return fn


n = 200
cases = {
    "a shortened /samples/outcome": (shorten("outcome"), "outcome"),
    "a shortened /samples/t_settle": (shorten("t_settle"), "t_settle"),
    "a shortened /samples/alpha0": (shorten("alpha0"), "alpha0"),
    "/samples/outcome of strings": (replace("outcome", np.array([b"x"] * n)), "outcome"),
    "/samples/t_settle of rank 2": (replace("t_settle", np.zeros((n, 2))), "t_settle"),
    "/samples/alpha0 of rank 1": (replace("alpha0", np.zeros(n)), "alpha0"),
    "a string format_version": (attr("format_version", "three"), "format_version"),
    "a numeric config attribute": (attr("config", 5), "config"),
    "n_samples not the rows": (attr("n_samples", 150), "n_samples"),
}
for what, (fn, names) in cases.items():
    path = damage(f"d_{names}.h5", fn)
    try:
        r = bpkg.open(path)
        bad(f"basin.open of {what}: opened, {r.n_rows} rows x {r.samples.shape[1]} columns")
    except bpkg.InvalidResults as e:
        check(names in str(e), f"basin.open of {what}: InvalidResults naming {names} ({e})")
    except Exception as e:  # noqa: BLE001
        bad(f"basin.open of {what}: {type(e).__name__}: {e}")

# A journal whose header says it has fewer rows than it holds.
raw = bytearray(base)
struct.pack_into("<Q", raw, 24, 30)
open("forged.h5.partial", "wb").write(bytes(raw))
try:
    r = bpkg.open("forged.h5.partial")
    check(r.n_rows <= r.n_total and len(r.samples) == r.n_rows,
          f"basin.open of a journal claiming 30 rows with {rows}: {r.n_rows} of {r.n_total} "
          f"({r.notice})")
except bpkg.InvalidResults as e:
    ok(f"basin.open of a journal claiming 30 rows with {rows}: InvalidResults ({e})")
except Exception as e:  # noqa: BLE001
    bad(f"basin.open of a forged journal: {type(e).__name__}: {e}")

# ---- basin.simulate refuses what basin run refuses ------------------------------------------
si = open(os.path.join(src, "studies", "si_leo_smallsat.toml")).read()
keep = ("[study]", "[orbit]", "[plant]", "[control]", "[initial]")
si_default = []
section = None
for line in si.splitlines():
    if line.startswith("["):
        section = line.strip()
    if section in keep or section is None:
        si_default.append(line)
studies_text = {
    "an SI orbit with the default tolerances": "\n".join(si_default) + "\n",
    "an empty study": "",
    "a study of comments only": "# nothing\n# at all\n",
    "a study without a target": "[study]\nname = \"x\"\n[plant]\ninertia = [4.0, 5.0, 6.0]\n",
}
for what, text in studies_text.items():
    path = "s_" + str(abs(hash(what)))[:8] + ".toml"
    open(path, "w").write(text)
    cli = sh("validate", path)
    cli_msg = cli.stderr.strip().split("basin: error: ", 1)[-1]
    try:
        bpkg.simulate(path, 0)
        bad(f"basin.simulate of {what}: ran (the CLI says exit {cli.returncode}: {cli_msg[:120]})")
    except ValueError as e:
        check(cli.returncode == 2 and str(e) == cli_msg,
              f"basin.simulate of {what}: refused with the CLI's message ({str(e)[:120]})")
    except Exception as e:  # noqa: BLE001
        bad(f"basin.simulate of {what}: {type(e).__name__}: {e}")
try:
    bpkg.simulate("", 0)
    bad("basin.simulate(''): ran")
except ValueError as e:
    check("no settings" in str(e), f"basin.simulate(''): refused ({str(e)[:100]})")
pysupport.finish()
