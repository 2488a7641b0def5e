"""The study config of a results file as a dict, and what the figures derive from it: nominal
values of distributions, the K_rel scale, the seed's thresholds on a swept axis, labels."""

import math
import tomllib

OUTCOME_NAMES = [
    "converged",
    "spurious_equilibrium",
    "not_settled",
    "diverged",
    "integrator_failure",
    "timeout",
    "settled_off_target",
    "drifting",
    "settled_on_forced_orbit",
]


def parse(text):
    """TOML text as a dict; None for empty text or text that is not TOML."""
    if not text:
        return None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return None


def nominal_scalar(v):
    """Nominal value of a literal or distribution table, as Distribution::nominal() defines it
    (engine/sampling/distributions.cpp): uniform midpoint, clamped normal mean, lognormal
    median, first choice. None when it cannot be read."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if not isinstance(v, dict):
        return None
    kind = v.get("dist")
    try:
        if kind == "uniform":
            return 0.5 * (float(v["low"]) + float(v["high"]))
        if kind == "normal":
            mean = float(v["mean"])
            return min(max(mean, float(v.get("low", -math.inf))), float(v.get("high", math.inf)))
        if kind == "lognormal":
            return float(v["median"])
        if kind == "choice":
            return float(v["values"][0])
    except (KeyError, TypeError, ValueError, IndexError):
        return None
    return None


def nominal_vector(v):
    if isinstance(v, list) and len(v) == 3:
        comps = [nominal_scalar(c) for c in v]
        return None if any(c is None for c in comps) else comps
    if isinstance(v, dict):
        c = nominal_scalar(v)
        return None if c is None else [c, c, c]
    return None


def nominal_model_max_moment(cfg):
    """Largest principal moment of the controller's nominal inertia model: K_rel is K divided by
    it (engine/study/sample.cpp). With an exact or nominal model it is the plant's nominal
    inertia. None when the config does not say."""
    if not cfg:
        return None
    plant = cfg.get("plant", {})
    control = cfg.get("control", {})
    model = control.get("model_inertia", "exact")
    moments = nominal_vector(model) if not isinstance(model, str) else None
    if moments is None:
        moments = nominal_vector(plant.get("inertia"))
    if moments is None:
        return None
    return max(moments)


def seed_thresholds(parameter, cfg):
    """The seed's stability thresholds on a swept axis as (value, label) pairs: V is positive
    definite for K > max(A, B, C) (eq. 1.6), and the seed claims a unique, globally stable
    target for K > K0 >= 2 max(A, B, C) (eq. 1.19). Empty for other parameters, or for K when
    the nominal inertia cannot be read from the config."""
    if parameter in ("control.K_rel", "K_rel"):
        scale, name = 1.0, "K_rel"
    elif parameter == "control.K":
        scale, name = nominal_model_max_moment(cfg), "K"
        if scale is None:
            return []
    else:
        return []
    f = (lambda x: f"{x:g}") if name == "K_rel" else (lambda x: f"{x:.4g}")
    return [
        (1.0 * scale, f"{name} = {f(1.0 * scale)}: V > 0 definite (1.6)"),
        (2.0 * scale, f"{name} = {f(2.0 * scale)}: seed's uniqueness claim (1.19)"),
    ]


QUANTITY_LABELS = {
    "err_n0": "initial error of n, err_n(0)",
    "err_m0": "initial error of m, err_m(0)",
    "angle0": "initial rotation angle from the target",
    "omega0_norm": "initial rate |ω1(0)|",
    "K_rel": "K_rel = K / max principal moment",
}

PARAMETER_LABELS = {
    "control.K_rel": "K_rel = K / max principal moment",
    "control.K": "K (λ = K ω0²)",
    "control.kd": "damping gain kd",
    "plant.inertia_scale": "plant inertia scale",
    "orbit.omega0": "orbital rate ω0",
    "initial.omega_sigma": "σ of initial ω1 components",
    "actuator.torque_max": "per-axis torque limit",
    "actuator.torque_max_norm": "torque norm limit",
    "actuator.wheel_torque_max": "wheel motor torque limit",
    "actuator.wheel_momentum_max": "wheel momentum limit",
    "control.period": "control period",
    "control.delay": "control delay",
    "sensor.attitude_noise_deg": "attitude noise σ per axis",
    "sensor.rate_noise": "rate noise σ per axis",
}


def with_units(label, units):
    return f"{label} [{units}]" if units else label
