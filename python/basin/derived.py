"""Per-run quantities derived from the stored fields: initial errors and rotation angle, |ω1(0)|,
K_rel, the model misalignment, the pointing direction of n in the orbital frame. The
definitions are those of the engine's basin maps (engine/study/tables.cpp)."""

import numpy as np

DEG = 180.0 / np.pi


def _target(r):
    c = (r.config or {}).get("control", {})
    n = np.asarray(c.get("n", [0.0, 0.0, 1.0]), dtype=float)
    m = np.asarray(c.get("m", [0.0, 1.0, 0.0]), dtype=float)
    return n / np.linalg.norm(n), m / np.linalg.norm(m)


def _angle(a, b):
    """Angle between the rows of a and the vector b, atan2(|a×b|, a·b)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), a @ b)


def err_n0(r):
    return _angle(r.field("alpha0"), _target(r)[0]) * DEG


def err_m0(r):
    return _angle(r.field("beta0"), _target(r)[1]) * DEG


def angle0(r):
    """Rotation angle [deg] of the initial attitude from the target: R0 maps (n, m, n×m) onto
    (α0, β0, α0×β0)."""
    n, m = _target(r)
    a, b = r.field("alpha0"), r.field("beta0")
    A = np.stack([a, b, np.cross(a, b)], axis=2)  # columns α0, β0, α0×β0
    T = np.stack([n, m, np.cross(n, m)], axis=1)
    R = A @ T.T
    tr = np.trace(R, axis1=1, axis2=2)
    # atan2 form: accurate near 0 and near 180 degrees.
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1), 0.5 * (tr - 1.0)) * DEG


def omega0_norm(r):
    return np.linalg.norm(r.field("omega_rel0"), axis=1)


def K_rel(r):
    ev = np.linalg.eigvalsh(r.field("model_inertia"))
    return r.field("K") / ev[:, -1]


def misalignment(r):
    """Relative model error ‖Θ̂ − Θ‖_F / ‖Θ‖_F."""
    th, mh = r.field("inertia"), r.field("model_inertia")
    return np.linalg.norm(mh - th, axis=(1, 2)) / np.linalg.norm(th, axis=(1, 2))


def pointing_orbital(r, which="alpha0"):
    """The body axis n in the orbital frame at t = 0 (rows (x, y, z); (0, 0, 1) at the target):
    its components along the orbital axes e_x = β×α, e_y = β, e_z = α."""
    n, _ = _target(r)
    a = r.field(which)
    b = r.field(which.replace("alpha", "beta"))
    ex = np.cross(b, a)
    return np.stack([ex @ n, b @ n, a @ n], axis=1)


def equal_area(v):
    """(X, Y): unit vectors v (rows) on the Lambert azimuthal equal-area projection centred on
    (0, 0, 1): the centre is (0, 0, 1), the rim of radius 2 its antipode, and equal areas of the
    sphere equal areas of the disc."""
    z = np.clip(v[:, 2], -1.0, 1.0)
    rho = np.sqrt(np.maximum(2.0 * (1.0 - z), 0.0))
    h = np.hypot(v[:, 0], v[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        X = np.where(h > 0, rho * v[:, 0] / h, 0.0)
        Y = np.where(h > 0, rho * v[:, 1] / h, 0.0)
    return X, Y


# /samples fields that are results of a run, never inputs (docs/RESULTS.md, "Outputs"): for
# files before format 4, which do not say so themselves (their `role` attribute).
OUTPUTS = {
    "outcome", "certified", "t_settle", "t_end", "err_n_final", "err_m_final", "V0", "V_final",
    "invariant_drift", "alpha_final", "beta_final", "omega_rel_final", "wheel_momentum_final",
    "wheel_momentum_max", "omega_rel_max", "window_start", "err_n_rms_window",
    "err_m_rms_window", "err_n_max_window", "err_m_max_window", "torque_peak", "torque_rms",
    "control_effort", "saturated_fraction", "wheel_momentum_peak", "momentum_limit_time",
    "n_steps", "n_rhs",
}


def perturbation_inputs(r):
    """The fields that a perturbation draws per run: those the file marks with a `perturbation`
    attribute (results format 4); in older files, by the sections' name prefixes."""
    if r.roles:
        return [n for n in r.fields() if n in r.perturbation_of and r.roles.get(n) == "input"]
    prefixes = ("disturbance_", "actuator_", "control_", "sensor_")
    return [n for n in r.fields() if n.startswith(prefixes) and n not in OUTPUTS]


def inputs(r):
    """The sampled inputs of every run that vary in the file, as (name, values, units, label)
    tuples: initial attitude errors, |ω1(0)|, inertia moments and products, K, K_rel, kd, kp, model
    misalignment, the initial wheel momentum, and every perturbation draw (vector draws by
    component and norm). Constant inputs (and the non-finite values of unset limits) are left
    out."""
    out = []

    def add(name, v, units, label):
        v = np.asarray(v, dtype=float)
        fin = v[np.isfinite(v)]
        if fin.size < 2 or np.ptp(fin) <= 1e-12 * max(1.0, np.abs(fin).max()):
            return
        for _, w, _, _ in out:  # an exact duplicate (a sweep value that is K_rel) adds nothing
            if w.shape == v.shape and np.allclose(w, v, rtol=1e-9, atol=0.0, equal_nan=True):
                return
        out.append((name, v, units, label))

    f = set(r.fields())
    add("err_n0", err_n0(r), "deg", "initial error of n, err_n(0)")
    add("err_m0", err_m0(r), "deg", "initial error of m, err_m(0)")
    add("angle0", angle0(r), "deg", "initial rotation angle from the target")
    add("omega0_norm", omega0_norm(r), r.units.get("omega_rel0", "rad/s"), "initial rate |ω1(0)|")
    th = r.field("inertia")
    for i, a in enumerate("xyz"):
        add(f"inertia_{a}{a}", th[:, i, i], r.units.get("inertia", ""), f"plant inertia Θ_{a}{a}")
    for i, j in ((1, 2), (0, 2), (0, 1)):  # the products (plant.inertia_products, misalignment)
        a, b = "xyz"[i], "xyz"[j]
        add(f"inertia_{a}{b}", th[:, i, j], r.units.get("inertia", ""), f"plant inertia Θ_{a}{b}")
    add("K_rel", K_rel(r), "", "K_rel = K / max eigenvalue of Θ̂")
    add("K", r.field("K"), r.units.get("K", ""), "gain K")
    add("kd", r.field("kd"), r.units.get("kd", ""), "damping gain kd")
    if "kp" in f:
        add("kp", r.field("kp"), r.units.get("kp", ""), "attitude gain kp")
    add("misalignment", misalignment(r), "", "model error ‖Θ̂ − Θ‖/‖Θ‖")
    if "wheel_momentum0" in f:
        add("wheel_momentum0_norm", np.linalg.norm(r.field("wheel_momentum0"), axis=1),
            r.units.get("wheel_momentum0", ""), "initial wheel momentum |H(0)|")
    for name in perturbation_inputs(r):
        v = r.field(name)
        u = r.units.get(name, "")
        if v.ndim == 1:
            add(name, v, u, name)
        elif v.ndim == 2 and v.shape[1] == 3:
            for i, a in enumerate("xyz"):
                add(f"{name}_{a}", v[:, i], u, f"{name} ({a})")
            add(f"{name}_norm", np.linalg.norm(v, axis=1), u, f"|{name}|")
    if r.sweep is not None and "sweep_value" in r.samples:
        add("sweep_value", r.samples["sweep_value"].to_numpy(), "",
            f"swept {r.sweep_parameter}")
    return out
