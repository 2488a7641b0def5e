#!/usr/bin/python3
"""Writes the summary tables of docs/FINDINGS.md from results files, read with the Python
package (python/basin/).

Usage: findings_tables.py RESULTS_DIR OUT.md STUDY [STUDY ...]
Each STUDY names RESULTS_DIR/STUDY.h5, written by `basin run`.
"""
import os
import sys

try:
    import h5py  # noqa: F401
    import numpy as np
    import pandas  # noqa: F401
except ImportError:
    if sys.executable != "/usr/bin/python3" and os.path.exists("/usr/bin/python3"):
        os.execv("/usr/bin/python3", ["/usr/bin/python3"] + sys.argv)
    raise

try:
    import basin
except ImportError:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
    import basin

OUTCOMES = basin.OUTCOME_NAMES


def fmt(x, spec=".4g"):
    return "-" if x is None or not np.isfinite(x) else format(x, spec)


def vec(row, name):
    return ", ".join(f"{row[f'{name}_{a}']:.4f}" for a in "xyz")


def study_rows(path):
    r = basin.open(path)
    s = r.summary_attrs
    # Files of older formats have no count of the codes they cannot hold: they count 0.
    counts = " / ".join(str(int(s.get("count_" + o, 0))) for o in OUTCOMES)
    codes = "/".join(str(k) for k in range(len(OUTCOMES)))
    out = [f"| runs | outcomes {codes} | P(converged) [95% Wilson] | t_settle p50/p95/max [s] "
           "| certified | RHS/run |", "|---|---|---|---|---|---|",
           f"| {int(s['n'])} | {counts} | {fmt(s['p_converged'], '.4f')} "
           f"[{fmt(s['ci_low'], '.4f')}, {fmt(s['ci_high'], '.4f')}] | "
           f"{fmt(s['t_settle_p50'])} / {fmt(s['t_settle_p95'])} / {fmt(s['t_settle_max'])} | "
           f"{int(s['count_certified'])} | {fmt(s['mean_n_rhs'], '.0f')} |"]
    if r.sweep is not None:
        sw = r.sweep
        out += ["", f"Sweep over `{r.sweep_parameter}`:", "",
                f"| value | n | outcomes {codes} | P(converged) [95% Wilson] | t_settle p50 [s] |",
                "|---|---|---|---|---|"]
        count_cols = [c for c in sw.columns if c.startswith("count_")]
        for _, row in sw.iterrows():
            c = " / ".join(str(int(row[k])) for k in count_cols)
            out.append(f"| {row['value']:g} | {int(row['n'])} | {c} | {row['p_converged']:.4f} "
                       f"[{row['ci_low']:.4f}, {row['ci_high']:.4f}] | {fmt(row['t_settle_p50'])} |")
    if r.equilibria is not None and r.sweep is None:
        e = r.equilibria
        out += ["", "Relative equilibria of the nominal configuration:", "",
                "| # | alpha | beta | U [J] | Morse index | unstable eigenvalues | target |",
                "|---|---|---|---|---|---|---|"]
        for i in range(len(e)):
            row = {k: e[k].iloc[i] for k in e.columns if not k.startswith("eigenvalue")}
            out.append(f"| {i} | ({vec(row, 'alpha')}) | ({vec(row, 'beta')}) | {row['U']:.4f} | "
                       f"{int(row['morse_index'])} | {int(row['n_unstable'])} | "
                       f"{'yes' if row['is_target'] else ''} |")
    if r.attractors is not None and r.sweep is None:
        at = r.attractors
        out += ["", f"Attractor census ({len(at)} clusters; the 8 largest):", "",
                "| alpha | beta | count | fraction [95% CI] | equilibrium row | target |",
                "|---|---|---|---|---|---|"]
        for i in np.argsort(-at["count"].to_numpy())[:8]:
            row = at.iloc[i]
            out.append(f"| ({vec(row, 'alpha')}) | ({vec(row, 'beta')}) | {int(row['count'])} | "
                       f"{row['fraction']:.4f} [{row['ci_low']:.4f}, {row['ci_high']:.4f}] | "
                       f"{int(row['equilibrium'])} | {'yes' if row['is_target'] else ''} |")
    fields = set(r.fields())
    if "wheel_momentum_final" in fields:
        H = np.linalg.norm(r.field("wheel_momentum_final"), axis=1)
        H0 = np.linalg.norm(r.field("wheel_momentum0"), axis=1)
        extra = ""
        if "wheel_momentum_max" in fields:
            Hm = r.field("wheel_momentum_max")
            extra = (f"; max over the run |H|: median {np.median(Hm):.3g}, p99 {np.quantile(Hm, 0.99):.3g}, "
                     f"max {Hm.max():.3g}")
        out += ["", f"Wheel momentum [N·m·s]: |H(0)| median {np.median(H0):.3g}; final |H| median "
                f"{np.median(H):.3g}, p99 {np.quantile(H, 0.99):.3g}, max {H.max():.3g}{extra}."]
    outc = r.field("outcome")
    errn = np.degrees(r.field("err_n_final"))
    if (outc == 1).any():
        out += ["", f"Final pointing error of runs at rest away from the target (outcome 1): "
                f"err_n median {np.median(errn[outc == 1]):.3g}°, max {errn[outc == 1].max():.3g}°."]
    if (outc == 6).any():
        errm = np.degrees(r.field("err_m_final"))
        worst = np.maximum(errn, errm)[outc == 6]
        out += ["", f"Final pointing error of runs at rest off target (outcome 6): "
                f"max(err_n, err_m) median {np.median(worst):.3g}°, max {worst.max():.3g}°."]
    if "err_n_rms_window" in fields and "sensor_attitude_noise_deg" in fields:
        ok = outc == 0
        if ok.any():
            rms = np.degrees(np.maximum(r.field("err_n_rms_window"), r.field("err_m_rms_window")))[ok]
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
