#!/usr/bin/python3
"""Writes the summary tables of docs/FINDINGS.md from results files.

Usage: findings_tables.py RESULTS_DIR OUT.md STUDY [STUDY ...]
Each STUDY names RESULTS_DIR/STUDY.h5, written by `basin run`.
"""
import os
import sys

try:
    import h5py
    import numpy as np
except ImportError:
    if sys.executable != "/usr/bin/python3" and os.path.exists("/usr/bin/python3"):
        os.execv("/usr/bin/python3", ["/usr/bin/python3"] + sys.argv)
    raise

OUTCOMES = ["converged", "spurious_equilibrium", "not_settled", "diverged",
            "integrator_failure", "timeout", "settled_off_target"]


def fmt(x, spec=".4g"):
    return "-" if x is None or not np.isfinite(x) else format(x, spec)


def study_rows(path):
    f = h5py.File(path, "r")
    s = f["summary"].attrs
    lines = []
    # Files of format 1 have no count_settled_off_target.
    counts = " / ".join(str(int(s.get("count_" + o, 0))) for o in OUTCOMES)
    lines.append(
        f"| {int(s['n'])} | {counts} | {fmt(s['p_converged'], '.4f')} "
        f"[{fmt(s['ci_low'], '.4f')}, {fmt(s['ci_high'], '.4f')}] | "
        f"{fmt(s['t_settle_p50'])} / {fmt(s['t_settle_p95'])} / {fmt(s['t_settle_max'])} | "
        f"{int(s['count_certified'])} | {fmt(s['mean_n_rhs'], '.0f')} |")
    out = ["| runs | outcomes 0/1/2/3/4/5/6 | P(converged) [95% Wilson] | t_settle p50/p95/max [s] "
           "| certified | RHS/run |", "|---|---|---|---|---|---|"] + lines
    if "sweep" in f:
        sw = f["sweep"]
        out += ["", f"Sweep over `{sw.attrs['parameter']}`:", "",
                "| value | n | outcomes 0/1/2/3/4/5/6 | P(converged) [95% Wilson] | t_settle p50 [s] |",
                "|---|---|---|---|---|"]
        for i, v in enumerate(sw["values"][:]):
            c = " / ".join(str(int(x)) for x in sw["counts"][i])
            out.append(f"| {v:g} | {int(sw['n'][i])} | {c} | {sw['p_converged'][i]:.4f} "
                       f"[{sw['ci_low'][i]:.4f}, {sw['ci_high'][i]:.4f}] | {fmt(sw['t_settle_p50'][i])} |")
    if "equilibria" in f and "sweep" not in f:
        e = f["equilibria"]
        out += ["", "Relative equilibria of the nominal configuration:", "",
                "| # | alpha | beta | U [J] | Morse index | unstable eigenvalues | target |",
                "|---|---|---|---|---|---|---|"]
        for i in range(len(e["U"])):
            a = ", ".join(f"{x:.4f}" for x in e["alpha"][i])
            b = ", ".join(f"{x:.4f}" for x in e["beta"][i])
            out.append(f"| {i} | ({a}) | ({b}) | {e['U'][i]:.4f} | {int(e['morse_index'][i])} | "
                       f"{int(e['n_unstable'][i])} | {'yes' if e['is_target'][i] else ''} |")
    if "attractors" in f and "sweep" not in f:
        at = f["attractors"]
        n = len(at["count"])
        out += ["", f"Attractor census ({n} clusters; the 8 largest):", "",
                "| alpha | beta | count | fraction [95% CI] | equilibrium row | target |",
                "|---|---|---|---|---|---|"]
        order = np.argsort(-at["count"][:])[:8]
        for i in order:
            a = ", ".join(f"{x:.4f}" for x in at["alpha"][i])
            b = ", ".join(f"{x:.4f}" for x in at["beta"][i])
            out.append(f"| ({a}) | ({b}) | {int(at['count'][i])} | {at['fraction'][i]:.4f} "
                       f"[{at['ci_low'][i]:.4f}, {at['ci_high'][i]:.4f}] | {int(at['equilibrium'][i])} | "
                       f"{'yes' if at['is_target'][i] else ''} |")
    smp = f["samples"]
    if "wheel_momentum_final" in smp:
        H = np.linalg.norm(smp["wheel_momentum_final"][:], axis=1)
        H0 = np.linalg.norm(smp["wheel_momentum0"][:], axis=1)
        extra = ""
        if "wheel_momentum_max" in smp:
            Hm = smp["wheel_momentum_max"][:]
            extra = (f"; max over the run |H|: median {np.median(Hm):.3g}, p99 {np.quantile(Hm, 0.99):.3g}, "
                     f"max {Hm.max():.3g}")
        out += ["", f"Wheel momentum [N·m·s]: |H(0)| median {np.median(H0):.3g}; final |H| median "
                f"{np.median(H):.3g}, p99 {np.quantile(H, 0.99):.3g}, max {H.max():.3g}{extra}."]
    outc = smp["outcome"][:]
    errn = np.degrees(smp["err_n_final"][:])
    if (outc == 1).any():
        out += ["", f"Final pointing error of runs at rest away from the target (outcome 1): "
                f"err_n median {np.median(errn[outc == 1]):.3g}°, max {errn[outc == 1].max():.3g}°."]
    if (outc == 6).any():
        errm = np.degrees(smp["err_m_final"][:])
        worst = np.maximum(errn, errm)[outc == 6]
        out += ["", f"Final pointing error of runs at rest off target (outcome 6): "
                f"max(err_n, err_m) median {np.median(worst):.3g}°, max {worst.max():.3g}°."]
    if "err_n_rms_window" in smp and "sensor_attitude_noise_deg" in smp:
        ok = outc == 0
        if ok.any():
            rms = np.degrees(np.maximum(smp["err_n_rms_window"][:], smp["err_m_rms_window"][:]))[ok]
            out += ["", f"Pointing of converged runs over the final window: RMS median "
                    f"{np.median(rms):.3g}°, p95 {np.quantile(rms, 0.95):.3g}°."]
    return out


def main():
    results, out_path, studies = sys.argv[1], sys.argv[2], sys.argv[3:]
    md = ["# Findings: summary tables", "",
          "Generated by `bash analysis/make_findings.sh` from results/<study>.h5; do not edit by hand.", ""]
    for s in studies:
        path = os.path.join(results, s + ".h5")
        if not os.path.exists(path):
            continue
        md += [f"## {s}", "", f"Config: `studies/{s}.toml`.", ""] + study_rows(path) + [""]
    with open(out_path, "w") as f:
        f.write("\n".join(md) + "\n")


if __name__ == "__main__":
    main()
