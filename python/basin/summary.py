"""What a study set, read from its resolved config (the root attribute `config_resolved`,
docs/RESULTS.md): the rows of the report's Study table, grouped (orbit, plant, control law and
only the gains it uses, sampled control, actuator, sensors, disturbances, initial conditions,
integrator and horizon, the convergence criteria that decide the study, requirements), and the
convergence rule the runs used (docs/MODEL.md#two-rules-instantaneous-and-window)."""

import math

from .config import nominal_scalar

# The gains each law reads (docs/MODEL.md#control-laws); quaternion_pd's stiffness is kp
# (λ = K ω0² when kp is not set), so K is not one of its gains.
LAW_GAINS = {
    "full_state": ("K", "K_rel", "kd"),
    "rate_free": ("K", "K_rel", "kd"),
    "gyrostat": ("K", "K_rel", "kd"),
    "quaternion_pd": ("kp", "kd"),
}
GAIN_UNITS = {"K": "kg*m^2", "kd": "N*m*s", "kp": "N*m/rad", "K_rel": ""}


def show(v):
    """A config value for reading: distributions as uniform(low = …, high = …), normal(…)."""
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        if v and all(isinstance(x, dict) for x in v) and all(x == v[0] for x in v):
            return show(v[0]) + " per component"
        return "[" + ", ".join(show(x) for x in v) + "]"
    if isinstance(v, dict) and "dist" in v:
        args = ", ".join(f"{k} = {show(x)}" for k, x in v.items()
                         if k != "dist" and not (k in ("low", "high") and isinstance(x, float)
                                                 and math.isinf(x)))
        return f"{v['dist']}({args})"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {show(x)}" for k, x in v.items()) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    return str(v)


def _with(v, unit):
    """v with its unit (none for a keyword such as "exact")."""
    return f"{show(v)} {unit}".rstrip() if unit and not isinstance(v, str) else show(v)


def _nonzero(v):
    """Whether a literal, a distribution or a vector of them can be other than 0."""
    if isinstance(v, list):
        return any(_nonzero(x) for x in v)
    if isinstance(v, dict):
        if "dist" not in v:
            return any(_nonzero(x) for x in v.values())
        if v["dist"] == "choice":
            return any(x != 0 for x in v.get("values", []))
        return True  # a continuous distribution draws 0 with probability 0
    return isinstance(v, (int, float)) and not isinstance(v, bool) and v != 0


def resolved_rule(cfg, stored=None):
    """(rule, why): the convergence rule the runs used. `stored` is the file's root attribute
    convergence_rule, the engine's own resolution of `auto`; a file written before it has none,
    and `auto` is resolved here as the engine does it (the window rule for a noisy loop, a
    [sensor] sigma > 0, or a periodically forced one, an eccentric orbit or a torque_periodic;
    else instantaneous)."""
    conv = cfg.get("convergence", {})
    rule = conv.get("rule", "auto")
    if rule != "auto":
        return rule, "set by convergence.rule"
    if stored in ("window", "instantaneous"):
        return stored, "auto: " + ("the loop is noisy or periodically forced" if stored == "window"
                                   else "a noise-free, unforced loop")
    sensor = cfg.get("sensor", {})
    if _nonzero(sensor.get("attitude_noise_deg", 0)) or _nonzero(sensor.get("rate_noise", 0)):
        return "window", "auto: sensor noise"
    if float(cfg.get("orbit", {}).get("eccentricity", 0) or 0) > 0:
        return "window", "auto: eccentric orbit"
    periodic = cfg.get("disturbance", {}).get("torque_periodic")
    if isinstance(periodic, dict) and _nonzero(periodic.get("amplitude", 0)):
        return "window", "auto: periodic torque"
    return "instantaneous", "auto: noise-free, unforced loop"


def _gains(cfg):
    c = cfg.get("control", {})
    law = c.get("law", "full_state")
    omega0 = nominal_scalar(cfg.get("orbit", {}).get("omega0", 1.0)) or 1.0
    rows = []
    for g in LAW_GAINS.get(law, ("K", "K_rel", "kd", "kp")):
        if g in c:
            rows.append((g, _with(c[g], GAIN_UNITS[g])))
    if law == "quaternion_pd" and "kp" not in c:
        k = nominal_scalar(c.get("K"))
        lam = "" if k is None else f" = {k * omega0 * omega0:g} N*m/rad"
        rows.append(("kp", f"not set: λ = K ω0²{lam}"))
    elif law != "quaternion_pd" and "K" in c and "K_rel" not in c:
        k = nominal_scalar(c["K"])
        if k is not None:
            rows.append(("λ = K ω0²", f"{k * omega0 * omega0:g} N*m"))
    return rows


def _section(cfg, name, keys, units=None):
    sec = cfg.get(name, {}) or {}
    units = units or {}
    return [(k, _with(sec[k], units.get(k, ""))) for k in keys if k in sec]


def _orbit(cfg):
    o = cfg.get("orbit", {})
    rows = _section(cfg, "orbit", ("omega0", "eccentricity", "true_anomaly0_deg"),
                    {"omega0": "rad/s", "true_anomaly0_deg": "deg"})
    w = nominal_scalar(o.get("omega0", 1.0))
    if w:
        rows.append(("orbital period 2π/ω0", f"{2 * math.pi / w:.6g} s"))
    return rows


def _plant(cfg):
    rows = _section(cfg, "plant", ("model", "inertia", "inertia_products",
                                   "inertia_misalignment_deg", "wheel_inertia",
                                   "wheel_momentum0"),
                    {"inertia": "kg*m^2", "inertia_products": "kg*m^2",
                     "inertia_misalignment_deg": "deg", "wheel_inertia": "kg*m^2",
                     "wheel_momentum0": "N*m*s"})
    return rows


def _control(cfg):
    c = cfg.get("control", {})
    rows = [("law", c.get("law", "?"))]
    if "target" in c:
        rows.append(("target", show(c["target"])))
    else:
        rows.append(("target n, m", f"{show(c.get('n'))}, {show(c.get('m'))}"))
    rows += _gains(cfg)
    rows += _section(cfg, "control", ("model_inertia",), {"model_inertia": "kg*m^2"})
    period = c.get("period")
    if period is None or period == 0:
        rows.append(("control", "continuous (no period)"))
    else:
        rows.append(("period", _with(period, "s")))
        rows.append(("delay", _with(c.get("delay", 0), "s")))
    return rows


def _actuator(cfg):
    if not cfg.get("actuator"):
        return [("actuator", "ideal: no limit")]
    return _section(cfg, "actuator", ("torque_max", "torque_max_norm", "wheel_torque_max",
                                      "wheel_momentum_max"),
                    {"torque_max": "N*m", "torque_max_norm": "N*m", "wheel_torque_max": "N*m",
                     "wheel_momentum_max": "N*m*s"})


def _sensor(cfg):
    if not cfg.get("sensor"):
        return [("sensors", "exact: no noise, no bias")]
    return _section(cfg, "sensor", ("attitude_noise_deg", "rate_noise", "rate_bias"),
                    {"attitude_noise_deg": "deg (1σ per axis)", "rate_noise": "rad/s (1σ per axis)",
                     "rate_bias": "rad/s"})


def _disturbance(cfg):
    d = cfg.get("disturbance", {}) or {}
    if not d:
        return [("disturbances", "none")]
    rows = _section(cfg, "disturbance", ("torque_body", "torque_orbital"),
                    {"torque_body": "N*m", "torque_orbital": "N*m"})
    p = d.get("torque_periodic")
    if isinstance(p, dict):
        rows.append(("torque_periodic", f"amplitude {_with(p.get('amplitude'), 'N*m')}, "
                                        f"phase {_with(p.get('phase_deg', 0), 'deg')}"))
    return rows


def _initial_and_horizon(cfg):
    i = cfg.get("initial", {})
    rows = [("initial attitude", show(i.get("attitude", "uniform"))),
            ("initial ω_rel", _with(i.get("omega_rel"), "rad/s"))]
    g = cfg.get("integrator", {})
    rows.append(("integrator", f"{g.get('method', '?')}, rtol {show(g.get('rtol'))}, "
                               f"atol {show(g.get('atol'))}"))
    if "t_final" in g:
        rows.append(("horizon t_final", _with(g["t_final"], "s")))
    if "orbits" in g:
        rows.append(("horizon", f"{show(g['orbits'])} orbits"))
    return rows


def _convergence(cfg, stored_rule=None):
    conv = cfg.get("convergence", {})
    rule, why = resolved_rule(cfg, stored_rule)
    rows = [("rule", f"{rule} ({why})"),
            ("angle_tol_deg", _with(conv.get("angle_tol_deg"), "deg"))]
    w = conv.get("window")
    omega0 = nominal_scalar(cfg.get("orbit", {}).get("omega0", 1.0)) or 1.0
    window = _with(w, "s") if w is not None else f"one orbit, {2 * math.pi / omega0:.6g} s"
    if rule == "window":
        rows += [("window", window),
                 ("pointing_quantile", show(conv.get("pointing_quantile", 0.95))),
                 ("drift_fraction", show(conv.get("drift_fraction", 0.5))),
                 ("rate_tol", _with(conv.get("rate_tol"), "rad/s")
                  + " (the rest test of the at-rest outcomes only)")]
    else:
        rows += [("rate_tol", _with(conv.get("rate_tol"), "rad/s")),
                 ("dwell", _with(conv.get("dwell"), "s")),
                 ("drift_fraction", show(conv.get("drift_fraction", 0.5))),
                 ("window (the final-window metrics)", window)]
    rows += _section(cfg, "convergence", ("equilibrium_margin_deg", "rate_bound",
                                          "momentum_bound", "early_stop"),
                     {"equilibrium_margin_deg": "deg", "rate_bound": "rad/s",
                      "momentum_bound": "N*m*s"})
    return rows


def _requirements(cfg):
    req = cfg.get("requirements", {}) or {}
    rows = [(k, show(v)) for k, v in req.items() if k != "confidence"]
    if rows:
        rows.append(("confidence", show(req.get("confidence", 0.95))))
    return rows or [("requirements", "none stated")]


def study_table(r):
    """[(group, [(key, value), …]), …]: every parameter the study set, from its resolved config
    (the config as written for a file without one)."""
    cfg = r.config or {}
    st = cfg.get("study", {})
    per_row = r.n_rows // max(1, r.n_sweep)
    study = [("name", st.get("name", r.name)), ("runs", f"{r.n_rows} ({per_row} per sweep value)"
                                                 if r.sweep is not None else str(r.n_rows)),
             ("seed", str(r.seed)), ("confidence", show(st.get("confidence", 0.95)))]
    sw = cfg.get("sweep", {})
    if sw:
        vals = sw.get("values", sw.get("range"))
        study.append(("sweep", f"{sw.get('parameter')} over {show(vals)}"))
    groups = [("study", study), ("orbit", _orbit(cfg)), ("plant", _plant(cfg)),
              ("control", _control(cfg)), ("actuator", _actuator(cfg)),
              ("sensors", _sensor(cfg)), ("disturbances", _disturbance(cfg)),
              ("initial conditions, integrator, horizon", _initial_and_horizon(cfg)),
              ("convergence criteria", _convergence(cfg, getattr(r, "convergence_rule", None))),
              ("requirements", _requirements(cfg))]
    return [(g, rows) for g, rows in groups if rows]
