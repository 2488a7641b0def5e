#!/usr/bin/python3
"""End-to-end test of analysis/basin_plots.py.

Arguments: $1 = the basin executable, $2 = a scratch directory; BASIN_SOURCE_DIR = repo root.
Runs a tiny K_rel sweep (3 values x 60 samples, a non-principal target so that K_rel = 0.5 has a
spurious attractor), plots it, and checks that every expected PNG exists, is a PNG, is not
trivially small and is not blank; checks the exit codes of bad inputs, the seed's threshold
lines and the script's Wilson interval against the engine's. Prints `N passed, M failed` last
and exits 1 on any failure. Nothing here is random beyond the study's fixed seed.
"""

import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

PASSED = 0
FAILED = 0


def check(ok, what):
    global PASSED, FAILED
    if ok:
        PASSED += 1
        print(f"ok    {what}")
    else:
        FAILED += 1
        print(f"FAIL  {what}")
    return ok


STUDY = """
[study]
name = "plots_test"
samples = 60
seed = 1979

[orbit]
omega0 = 1.0

[plant]
model = "rigid"
inertia = [4.0, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.6, 0.8]
m = [0.0, 0.8, -0.6]
K_rel = 1.5
kd = 1.0
model_inertia = "exact"

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[integrator]
method = "dopri5"
rtol = 1e-8
atol = 1e-11
t_final = 150.0

[convergence]
angle_tol_deg = 0.1
rate_tol = 1e-4
dwell = 10.0
rate_bound = 1e3

[sweep]
parameter = "control.K_rel"
values = [0.5, 1.5, 2.5]
"""

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# The plots of this study are 39-57 kB; at the same size and dpi an empty canvas is ~3 kB and
# a figure with one empty pair of axes ~10 kB, so 15 kB separates a plot from an empty frame.
MIN_PNG_BYTES = 15000


def png_ok(path):
    """Magic bytes, IHDR size and a non-blank image (more than one colour present)."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if head[:8] != PNG_MAGIC or head[12:16] != b"IHDR":
        return False, "bad PNG signature"
    w = int.from_bytes(head[16:20], "big")
    h = int.from_bytes(head[20:24], "big")
    if w < 300 or h < 200:
        return False, f"image only {w}x{h}"
    size = os.path.getsize(path)
    if size < MIN_PNG_BYTES:
        return False, f"only {size} bytes"
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    rgb = img[..., :3].reshape(-1, 3)
    colours = np.unique(np.round(rgb * 255).astype(np.uint8), axis=0).shape[0]
    if colours < 4:
        return False, f"only {colours} colours: blank"
    return True, f"{w}x{h}, {size} bytes, {colours} colours"


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def main():
    if len(sys.argv) != 3:
        print("usage: plots_test.py BASIN_EXE SCRATCH_DIR")
        return 2
    exe, scratch = sys.argv[1], sys.argv[2]
    src = os.environ.get("BASIN_SOURCE_DIR") or os.path.abspath(
        os.path.join(os.path.dirname(__file__), "..", "..")
    )
    script = os.path.join(src, "analysis", "basin_plots.py")
    # Importing the script must not leave a __pycache__ in the source tree.
    sys.dont_write_bytecode = True
    sys.path.insert(0, os.path.join(src, "analysis"))
    import basin_plots  # noqa: E402 - the module under test

    if os.path.isdir(scratch):
        shutil.rmtree(scratch)
    os.makedirs(scratch)
    study = os.path.join(scratch, "plots_test.toml")
    with open(study, "w") as fh:
        fh.write(STUDY)
    h5 = os.path.join(scratch, "plots_test.h5")

    r = run([exe, "run", study, "-o", h5, "--quiet"])
    if not check(r.returncode == 0 and os.path.isfile(h5), f"basin run exits 0 (rc={r.returncode})"):
        print(r.stdout, r.stderr)
        print(f"{PASSED} passed, {FAILED} failed")
        return 1

    with h5py.File(h5, "r") as f:
        map_names = sorted(f["basin_maps"].keys())
        sweep_counts = f["sweep/counts"][()]
        sweep_n = f["sweep/n"][()]
        sweep_lo, sweep_hi = f["sweep/ci_low"][()], f["sweep/ci_high"][()]
        conf = float(f["sweep"].attrs["confidence"])
        n_spurious_clusters = int(np.sum(f["attractors/is_target"][()] == 0))
    check(len(map_names) >= 2, f"the file has basin maps ({map_names})")
    check(n_spurious_clusters >= 1, "the study has a spurious attractor for the census to show")

    # The script's Wilson interval (used for the runs not at rest) must agree with the engine's.
    worst = 0.0
    for k, n, lo, hi in zip(sweep_counts[:, 0], sweep_n, sweep_lo, sweep_hi):
        wl, wh = basin_plots.wilson(int(k), int(n), conf)
        worst = max(worst, abs(wl - lo), abs(wh - hi))
    check(worst < 1e-12, f"Wilson interval matches the engine's /sweep (max diff {worst:.2e})")

    # The seed's thresholds: K_rel 1 and 2; for K, 1x and 2x the largest nominal moment (6).
    cfg = basin_plots.parse_config(STUDY)
    t_rel = [x for x, _ in basin_plots.seed_thresholds("control.K_rel", cfg)]
    t_abs = [x for x, _ in basin_plots.seed_thresholds("control.K", cfg)]
    check(t_rel == [1.0, 2.0], f"K_rel thresholds at 1 and 2 ({t_rel})")
    check(t_abs == [6.0, 12.0], f"K thresholds at max moment 6 and 12 ({t_abs})")
    cfg_dist = basin_plots.parse_config(
        STUDY.replace("inertia = [4.0, 5.0, 6.0]",
                      "inertia = [4.0, 5.0, { dist = \"uniform\", low = 6.0, high = 8.0 }]"))
    t_dist = [x for x, _ in basin_plots.seed_thresholds("control.K", cfg_dist)]
    check(t_dist == [7.0, 14.0], f"K thresholds use the nominal of a distribution ({t_dist})")
    check(basin_plots.seed_thresholds("control.K", None) == [], "no config: no K thresholds")
    check(basin_plots.seed_thresholds("control.kd", cfg) == [], "kd sweeps have no thresholds")

    # Plot with the system interpreter.
    out = os.path.join(scratch, "png")
    r = run([sys.executable, script, h5, "-o", out, "--prefix", "t"])
    check(r.returncode == 0, f"basin_plots.py exits 0 (rc={r.returncode}) {r.stderr.strip()}")
    expected = [os.path.join(out, f"t_basin_map_{m}.png") for m in map_names]
    expected += [os.path.join(out, f"t_{k}.png")
                 for k in ("sweep", "sweep_metrics", "attitude_sphere", "settle_cdf", "attractors")]
    expected += [os.path.join(out, f"t_metric_{m}.png")
                 for m in ("err_n_rms_window", "err_m_rms_window", "err_n_max_window",
                           "err_m_max_window", "torque_peak", "torque_rms", "saturated_fraction")]
    listed = [line.strip() for line in r.stdout.splitlines() if line.strip()]
    check(sorted(listed) == sorted(expected),
          f"stdout lists exactly the {len(expected)} expected files")
    for p in expected:
        if check(os.path.isfile(p), f"exists: {os.path.basename(p)}"):
            ok, why = png_ok(p)
            check(ok, f"valid, non-trivial PNG: {os.path.basename(p)} ({why})")

    # Invoked by another interpreter (`python3` on PATH need not have numpy/h5py/matplotlib),
    # the script must re-execute itself under /usr/bin/python3 and still work.
    other = shutil.which("python3")
    if other and os.path.realpath(other) != os.path.realpath(sys.executable):
        out2 = os.path.join(scratch, "png_other")
        r = run([other, script, h5, "-o", out2])
        n2 = len([x for x in os.listdir(out2) if x.endswith(".png")]) if os.path.isdir(out2) else 0
        check(r.returncode == 0 and n2 == len(expected),
              f"works under {other} (rc={r.returncode}, {n2} PNGs) {r.stderr.strip()}")
    else:
        print(f"note: python3 on PATH is {sys.executable}; the re-exec path is not exercised")

    # Bad inputs: exit 2 and a message naming the file.
    missing = os.path.join(scratch, "does_not_exist.h5")
    r = run([sys.executable, script, missing, "-o", out])
    check(r.returncode == 2 and "does_not_exist.h5" in r.stderr,
          f"missing file: exit 2 naming it (rc={r.returncode})")
    junk = os.path.join(scratch, "junk.h5")
    with open(junk, "w") as fh:
        fh.write("not hdf5\n")
    r = run([sys.executable, script, junk, "-o", out])
    check(r.returncode == 2 and "junk.h5" in r.stderr, f"non-HDF5 file: exit 2 (rc={r.returncode})")
    foreign = os.path.join(scratch, "foreign.h5")
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "something-else"
    r = run([sys.executable, script, foreign, "-o", out])
    check(r.returncode == 2 and "foreign.h5" in r.stderr,
          f"HDF5 that is not basin-results: exit 2 (rc={r.returncode})")
    broken = os.path.join(scratch, "broken.h5")
    shutil.copy(h5, broken)
    with h5py.File(broken, "a") as f:
        del f["samples/outcome"]
    r = run([sys.executable, script, broken, "-o", out])
    check(r.returncode == 2 and "samples/outcome" in r.stderr,
          f"file without samples/outcome: exit 2 naming the dataset (rc={r.returncode})")

    print(f"{PASSED} passed, {FAILED} failed")
    return 0 if FAILED == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
