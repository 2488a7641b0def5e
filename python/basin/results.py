"""Reading a basin results file (docs/RESULTS.md) or the `.partial` journal of an unfinished
study into pandas and xarray: `basin.open(path)` returns a Results.

Files of format 2 and of format 3 read alike: in format 3 `outcome` may be an HDF5 enum (its
names are then the file's), /samples may hold dimension-scale datasets (`run`, `xyz`, `sweep`;
skipped as fields), the root may hold `config_resolved` (preferred for `config`) and
`overrides`, and basin maps may hold per-sweep-row counts `n_rows` / `converged_rows`."""

import os

import h5py
import numpy as np
import pandas as pd

from . import config as _config
from . import extension, journal
from . import stats as _stats
from .errors import InvalidResults  # noqa: F401 - basin.results.InvalidResults is public

AXES = ("x", "y", "z")


def _str(v, default=""):
    if v is None:
        return default
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray) and v.shape == ():
        return _str(v[()], default)
    return str(v)


def _attrs(obj):
    out = {}
    for k, v in obj.attrs.items():
        if isinstance(v, bytes):
            v = v.decode("utf-8", "replace")
        elif isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, np.ndarray):
            v = [x.decode() if isinstance(x, bytes) else x for x in v.tolist()]
        out[k] = v
    return out


def _is_scale(ds):
    """A dimension scale (HDF5 DS API; format 3 names the run, xyz and sweep axes so)."""
    try:
        return bool(h5py.h5ds.is_scale(ds.id))
    except (AttributeError, TypeError, ValueError):
        return _str(ds.attrs.get("CLASS")) == "DIMENSION_SCALE"


def _outcome_names(ds):
    """Outcome names of an outcome dataset: an HDF5 enum's members in code order, else a
    `names` attribute, else the documented codes (docs/RESULTS.md)."""
    mapping = h5py.check_enum_dtype(ds.dtype)
    names = list(_config.OUTCOME_NAMES)
    if mapping:
        by_code = {int(v): k for k, v in mapping.items()}
        top = max(max(by_code), len(names) - 1)
        names = [by_code.get(c, names[c] if c < len(names) else f"outcome_{c}") for c in range(top + 1)]
        return names
    for key in ("names", "outcome_names"):
        if key in ds.attrs:
            v = ds.attrs[key]
            if isinstance(v, (str, bytes)):
                v = [s.strip() for s in _str(v).split(",")]
            return [_str(x) for x in v]
    return names


def expand_columns(name, values):
    """A field of shape [N], [N,3] or [N,3,3] as DataFrame columns: `name`, `name_x`…, or
    `name_xx`, `name_xy`…"""
    a = np.asarray(values)
    if a.ndim == 1:
        return {name: a}
    if a.ndim == 2 and a.shape[1] == 3:
        return {f"{name}_{AXES[i]}": a[:, i] for i in range(3)}
    if a.ndim == 3 and a.shape[1:] == (3, 3):
        return {f"{name}_{AXES[i]}{AXES[j]}": a[:, i, j] for i in range(3) for j in range(3)}
    if a.ndim == 2:
        return {f"{name}_{i}": a[:, i] for i in range(a.shape[1])}
    raise ValueError(f"{name}: unsupported shape {a.shape}")


def require_runs(r):
    """Raises InvalidResults when r holds no run (a journal before its first finished run)."""
    if r.n_rows == 0:
        raise InvalidResults(f"{r.path}: no finished run yet" + (
            f" (an unfinished study of {r.n_total} runs); try again later" if r.partial else ""))


class BasinMap:
    """One /basin_maps group: edges, counts, converged fraction with Wilson CI, and the
    per-sweep-row counts (from the file's `n_rows`/`converged_rows` when present)."""

    def __init__(self, name, x, y, x_edges, y_edges, x_units, y_units, n, converged, p, lo, hi,
                 confidence, n_rows=None, converged_rows=None):
        self.name, self.x, self.y = name, x, y
        self.x_edges, self.y_edges = x_edges, y_edges
        self.x_units, self.y_units = x_units, y_units
        self.n, self.converged, self.p, self.ci_low, self.ci_high = n, converged, p, lo, hi
        self.confidence = confidence
        self.n_rows, self.converged_rows = n_rows, converged_rows

    @property
    def two_d(self):
        return bool(self.y)

    def row(self, s):
        """(n, converged, p, ci_low, ci_high) of sweep row s, or None without per-row counts."""
        if self.n_rows is None:
            return None
        n = self.n_rows[s]
        k = self.converged_rows[s]
        with np.errstate(invalid="ignore", divide="ignore"):
            p = np.where(n > 0, k / np.maximum(n, 1), np.nan)
        lo, hi = _stats.wilson_arrays(k, n, self.confidence)
        return n, k, p, lo, hi


class Results:
    """One study's results. Attributes: path, partial (True for a `.partial` journal), complete,
    format_version, engine_version, config_text, config (dict), overrides, command_line (the
    command that wrote the file, None for a file without it or a journal), convergence_rule
    ("window" or "instantaneous": the rule that judged the runs; None when not recorded),
    stopping (a study run under `basin run --until`: dict of the root attributes stopping_*
    without the prefix, e.g. {"rules": ..., "met": 1, "blocks": 23, ...}; None otherwise),
    warnings (what `basin validate` warned about, results format 4), seed, n_rows, n_total (rows the study will
    have), outcome_names; DataFrames samples, summary, sweep, attractors, equilibria,
    forced_orbit, diagnostics (None when the file has no such table); basin_maps (dict name →
    BasinMap); trajectories (dict row → DataFrame of the time series the study kept,
    /trajectories; empty when it kept none) and trajectories_attrs (the selection)."""

    def __init__(self):
        self.path = None
        self.partial = False
        self.complete = True
        self.format_version = None
        self.engine_version = ""
        self.created_utc = ""
        self.config_text = ""
        self.config_resolved_text = ""
        self.config = None
        self.overrides = ""
        self.command_line = None  # the command that wrote the file; None when not recorded
        self.convergence_rule = None  # "window" or "instantaneous"; None when not recorded
        self.stopping = None  # the stopping_* root attributes of a study run with --until
        self.warnings = []
        self.seed = None
        self.n_rows = 0
        self.n_total = 0
        self.outcome_names = list(_config.OUTCOME_NAMES)
        self.samples = None
        self.summary = None
        self.summary_attrs = {}
        self.sweep = None
        self.sweep_parameter = None
        self.attractors = None
        self.equilibria = None
        self.forced_orbit = None
        self.diagnostics = None
        self.basin_maps = {}
        self.trajectories = {}
        self.trajectories_attrs = {}
        self._trajectory_arrays = {}
        self.units = {}
        self.descriptions = {}
        self.roles = {}            # field -> "identity", "input", "output" (format 4)
        self.perturbation_of = {}  # a perturbation's recorded field -> its section (format 4)
        self.notice = ""
        self._fields = {}

    # ---------------------------------------------------------------------------------------
    def __repr__(self):
        kind = "unfinished study (journal, samples only)" if self.partial else "results"
        rows = f"{self.n_rows} of {self.n_total} rows" if self.partial else f"{self.n_rows} rows"
        name = (self.config or {}).get("study", {}).get("name", "?")
        return f"<basin {kind} {os.path.basename(self.path)}: study {name!r}, {rows}>"

    @property
    def name(self):
        return (self.config or {}).get("study", {}).get("name", os.path.basename(self.path))

    @property
    def confidence(self):
        return float(self.summary_attrs.get("confidence", 0.95))

    @property
    def n_sweep(self):
        return len(self.sweep) if self.sweep is not None else (
            int(self.samples["sweep_index"].max()) + 1 if self.n_rows else 1)

    def sweep_value(self, s):
        return float(self.sweep["value"].iloc[s]) if self.sweep is not None else None

    def sweep_label(self, s):
        if self.sweep is None or self.sweep_parameter is None:
            return "all runs"
        return f"{self.sweep_parameter.split('.')[-1]} = {self.sweep_value(s):g}"

    def field(self, name):
        """A /samples field as stored: an array of shape [N], [N,3] or [N,3,3]. Raises
        InvalidResults naming the dataset when the file lacks it."""
        try:
            return self._fields[name]
        except KeyError:
            raise InvalidResults(f"{self.path}: dataset /samples/{name} is missing") from None

    def fields(self):
        return list(self._fields)

    def record(self, row):
        """Row `row` of /samples as {field: value}, with the file's shapes (scalars, (3,) and
        (3, 3) arrays) and outcome as its code: what basin.simulate returns for that sample."""
        out = {}
        for k, a in self._fields.items():
            v = a[row]
            out[k] = v.copy() if isinstance(v, np.ndarray) else v.item()
        return out

    # ---------------------------------------------------------------------------------------
    def outcome_table(self, by_sweep=False):
        """Runs per outcome with Wilson intervals: one row per outcome (and sweep row)."""
        conf = self.confidence
        code = self._fields["outcome"].astype(int)
        sw = self.samples["sweep_index"].to_numpy()
        rows = []
        groups = range(self.n_sweep) if by_sweep else [None]
        for s in groups:
            sel = np.ones(code.size, bool) if s is None else (sw == s)
            n = int(sel.sum())
            for c, name in enumerate(self.outcome_names):
                k = int(np.sum(code[sel] == c))
                lo, hi = _stats.wilson(k, n, conf)
                row = dict(outcome=name, code=c, count=k, n=n,
                           fraction=k / n if n else np.nan, ci_low=lo, ci_high=hi)
                if s is not None:
                    row = dict(sweep_index=s, sweep_value=self.sweep_value(s), **row)
                rows.append(row)
        df = pd.DataFrame(rows)
        return df if by_sweep else df.set_index("outcome")

    def to_xarray(self):
        """The results as an xarray Dataset: /samples fields on dimension `run` (vectors on
        (`run`, `xyz`), matrices on (`run`, `xyz`, `xyz_col`)), the /sweep table on dimension
        `sweep` (coordinate: the swept values), outcome as codes with CF flag_values and
        flag_meanings, units and descriptions as attributes."""
        import xarray as xr

        n = self.n_rows
        data = {}
        for k, a in self._fields.items():
            dims = ("run",) + (("xyz",) if a.ndim >= 2 else ()) + (("xyz_col",) if a.ndim == 3 else ())
            attrs = {}
            if self.units.get(k):
                attrs["units"] = self.units[k]
            if self.descriptions.get(k):
                attrs["description"] = self.descriptions[k]
            if k == "outcome":
                attrs["flag_values"] = np.arange(len(self.outcome_names), dtype=np.int8)
                attrs["flag_meanings"] = " ".join(self.outcome_names)
            data[k] = xr.Variable(dims, a, attrs)
        coords = {"run": np.arange(n), "xyz": list(AXES), "xyz_col": list(AXES)}
        if self.sweep is not None:
            coords["sweep"] = ("sweep", self.sweep["value"].to_numpy(),
                               {"long_name": self.sweep_parameter or ""})
            for col in self.sweep.columns:
                if col == "value":
                    continue
                data[f"sweep_{col}"] = xr.Variable(("sweep",), self.sweep[col].to_numpy())
        attrs = {"format_version": self.format_version or 0, "engine_version": self.engine_version,
                 "config": self.config_text, "partial": int(self.partial)}
        if self.trajectories:
            attrs["trajectory_rows"] = np.asarray(sorted(self.trajectories), dtype=np.int64)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def trajectory_xarray(self, row):
        """The kept time series of /samples row `row` (/trajectories/row_<row>) as an xarray
        Dataset on dimension `time` (coordinate t [s]; vectors on (`time`, `xyz`)), units and
        descriptions as attributes, the group's attributes (index, sweep_index, outcome, grid,
        ...) as the Dataset's. Raises KeyError when the study did not keep that row."""
        import xarray as xr

        arrays = self._trajectory_arrays[int(row)]
        data = {}
        for k, (a, attrs) in arrays.items():
            if k == "t":
                continue
            dims = ("time",) + (("xyz",) if a.ndim == 2 else ())
            data[k] = xr.Variable(dims, a, attrs)
        t, t_attrs = arrays["t"]
        coords = {"time": ("time", t, t_attrs), "xyz": list(AXES)}
        return xr.Dataset(data, coords=coords, attrs=dict(self.trajectories[int(row)].attrs["group"]))


# ------------------------------------------------------------------------------------------
def _samples_frame(r):
    cols = {}
    for k, a in r._fields.items():
        if k == "outcome":
            continue
        cols.update(expand_columns(k, a))
    n = r.n_rows
    if "sweep_index" not in cols:
        cols["sweep_index"] = np.zeros(n, dtype=np.int32)
    df = pd.DataFrame(cols)
    codes = r._fields["outcome"].astype(int)
    df.insert(1, "outcome", pd.Categorical.from_codes(codes, categories=r.outcome_names))
    if r.sweep is not None:
        values = r.sweep["value"].to_numpy()
        df.insert(2, "sweep_value", values[df["sweep_index"].to_numpy()])
    first = [c for c in ("index", "sweep_index", "sweep_value", "outcome") if c in df.columns]
    df = df[first + [c for c in df.columns if c not in first]]
    df.attrs["units"] = {c: u for c, u in ((c, _unit_of_column(r, c)) for c in df.columns) if u}
    df.attrs["sweep_parameter"] = r.sweep_parameter
    return df


def _unit_of_column(r, col):
    if col in r.units:
        return r.units[col]
    base = col.rsplit("_", 1)[0]
    return r.units.get(base, "")


def _table(g, skip=()):
    cols = {}
    for k, ds in g.items():
        if not isinstance(ds, h5py.Dataset) or _is_scale(ds) or k in skip:
            continue
        a = ds[()]
        if a.ndim == 0:
            continue
        cols.update(expand_columns(k, a))
    lengths = {len(v) for v in cols.values()}
    if len(lengths) > 1:
        raise InvalidResults(f"{g.file.filename}: {g.name}: columns of different lengths {sorted(lengths)}")
    return pd.DataFrame(cols)


def _attr(a, name, path, kind, default=None):
    """Root attribute `name` of kind int or str, checked: InvalidResults naming it when it has
    another type; `default` when it is missing."""
    if name not in a:
        return default
    v = a[name]
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v[()]
    if kind is int:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
            raise InvalidResults(f"{path}: root attribute {name} is not an integer ({v!r}); the "
                                 "file is damaged")
        return int(v)
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if not isinstance(v, str):
        raise InvalidResults(f"{path}: root attribute {name} is not a string ({type(v).__name__}); "
                             "the file is damaged")
    return v


def _check_field(path, name, ds, n, widths):
    """A /samples dataset must have the file's n rows, a numeric dtype and a field's shape
    ([n], [n, 3] or [n, 3, 3]; with the engine's field table, exactly its own)."""
    shape = ds.shape
    where = f"{path}: dataset /samples/{name}"
    if ds.dtype.kind not in "iuf" and not h5py.check_enum_dtype(ds.dtype):
        raise InvalidResults(f"{where} has dtype {ds.dtype}, not numbers; the file is damaged")
    if len(shape) == 0 or shape[0] != n:
        rows = shape[0] if len(shape) else "no"
        raise InvalidResults(f"{where} has {rows} rows, but the file has {n} (n_samples); the file "
                             "is damaged")
    want = widths.get(name)
    if want is not None:
        expect = (n,) if want == 1 else (n, 3) if want == 3 else (n, 3, 3)
        if shape != expect:
            raise InvalidResults(f"{where} has shape {shape}, not {expect}; the file is damaged")
    elif shape[1:] not in ((), (3,), (3, 3)):
        raise InvalidResults(f"{where} has shape {shape}, not that of a field; the file is damaged")
    if name == "outcome" and (len(shape) != 1 or ds.dtype.kind == "f"):
        raise InvalidResults(f"{where} is not one integer code per run; the file is damaged")


def _field_widths(r):
    """{field: elements per row} of the engine's field table for this study (the compiled
    extension's), or {} without it."""
    if not extension.available() or not r.config_text:
        return {}
    try:
        layout = extension.core().record_layout(r.config_text, r.path + ":config")
    except Exception:  # noqa: BLE001 - a stored config this build cannot read: no exact widths
        return {}
    return {row[0]: int(row[3]) for row in layout}


def _read_h5(path):
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InvalidResults(f"{path}: not a readable HDF5 file ({e})") from e
    try:
        with f:
            return _read_open_h5(path, f)
    except InvalidResults:
        raise
    except (OSError, KeyError, ValueError, TypeError, IndexError) as e:
        # Damage below what the checks above look at (a dataset that does not read, an
        # attribute of an unexpected kind): still the package's error, naming the file.
        raise InvalidResults(f"{path}: the file is damaged ({type(e).__name__}: {e})") from e


def _read_open_h5(path, f):
    if _str(f.attrs.get("format")) != "basin-results":
        raise InvalidResults(f"{path}: root attribute format is not \"basin-results\"; this "
                             "is not a basin results file")
    if "samples" not in f or "outcome" not in f["samples"]:
        raise InvalidResults(f"{path}: /samples/outcome is missing")
    r = Results()
    r.path = path
    a = f.attrs
    r.format_version = _attr(a, "format_version", path, int, 1)
    r.engine_version = _attr(a, "engine_version", path, str, "")
    r.created_utc = _attr(a, "created_utc", path, str, "")
    r.complete = _attr(a, "complete", path, int, 1) == 1
    r.config_text = _attr(a, "config", path, str, "")
    r.config_resolved_text = _attr(a, "config_resolved", path, str, "")
    r.config = _config.parse(r.config_resolved_text) or _config.parse(r.config_text)
    r.overrides = _attr(a, "overrides", path, str, "")
    r.command_line = _attr(a, "command_line", path, str, None)
    r.convergence_rule = _attr(a, "convergence_rule", path, str, None)
    if "stopping_rules" in a:
        r.stopping = {k[len("stopping_"):]: (_str(v) if isinstance(v, (bytes, str, np.bytes_)) else
                                             v.item() if hasattr(v, "item") else v)
                      for k, v in a.items() if k.startswith("stopping_")}
    r.warnings = [w for w in _attr(a, "warnings", path, str, "").split("\n") if w]
    r.seed = _attr(a, "seed", path, int, None)
    s = f["samples"]
    out_ds = s["outcome"]
    # The row count is the file's n_samples: a dataset with another one is damage, named.
    n = _attr(a, "n_samples", path, int, None)
    if n is None:
        n = out_ds.shape[0] if out_ds.ndim else 0
    r.n_rows = r.n_total = n
    r.outcome_names = _outcome_names(out_ds)
    widths = _field_widths(r)
    for k, ds in s.items():
        if not isinstance(ds, h5py.Dataset) or _is_scale(ds):
            continue
        _check_field(path, k, ds, n, widths)
        v = ds[()]
        if k == "outcome":
            v = v.astype(np.int64)
            if v.size and v.min() < 0:
                raise InvalidResults(f"{path}: dataset /samples/outcome holds the code "
                                     f"{int(v.min())}, which is no outcome; the file is damaged")
            # A code this package does not know (a newer basin's outcome) keeps its number.
            top = int(v.max()) if v.size else -1
            r.outcome_names += [f"unknown_{c}" for c in range(len(r.outcome_names), top + 1)]
            v = v.astype(np.int8) if top < 128 else v
        r._fields[k] = v
        r.units[k] = _str(ds.attrs.get("units"))
        r.descriptions[k] = _str(ds.attrs.get("description"))
        if "role" in ds.attrs:  # results format 4: what the field is, said by the file
            r.roles[k] = _str(ds.attrs.get("role"))
        if "perturbation" in ds.attrs:
            r.perturbation_of[k] = _str(ds.attrs.get("perturbation"))
    if "sweep" in f:
        g = f["sweep"]
        df = _table(g, skip=("counts",))
        df = df.rename(columns={"values": "value"})
        lead = [c for c in ("value", "n", "p_converged", "ci_low", "ci_high", "cp_low",
                            "cp_high") if c in df.columns]
        df = df[lead + [c for c in df.columns if c not in lead]]
        if "counts" in g:
            counts = g["counts"][()]
            for c in range(counts.shape[1]):
                nm = r.outcome_names[c] if c < len(r.outcome_names) else f"outcome_{c}"
                df[f"count_{nm}"] = counts[:, c]
        r.sweep = df
        r.sweep.attrs.update(_attrs(g))
        r.sweep_parameter = _str(g.attrs.get("parameter")) or None
    for name in ("attractors", "equilibria", "forced_orbit"):
        if name in f:
            g = f[name]
            pair = {"equilibria": ("eigenvalues_re", "eigenvalues_im", "eigenvalue"),
                    "forced_orbit": ("multipliers_re", "multipliers_im", "multiplier")}.get(name)
            df = _table(g, skip=pair[:2] if pair else ())
            if pair and pair[0] in g:
                ev = g[pair[0]][()] + 1j * g[pair[1]][()]
                for i in range(ev.shape[1]):
                    df[f"{pair[2]}_{i}"] = ev[:, i]
            df.attrs.update(_attrs(g))
            setattr(r, name, df)
    if "diagnostics" in f:
        r.diagnostics = _table(f["diagnostics"])
    if "summary" in f:
        r.summary_attrs = _attrs(f["summary"])
    if "basin_maps" in f:
        for name, g in f["basin_maps"].items():
            get = lambda k: g[k][()] if k in g else None  # noqa: E731
            conf = float(g.attrs.get("confidence", r.summary_attrs.get("confidence", 0.95)))
            r.basin_maps[name] = BasinMap(
                name, _str(g.attrs.get("x")), _str(g.attrs.get("y")), get("x_edges"),
                get("y_edges"), _str(g["x_edges"].attrs.get("units")) if "x_edges" in g else "",
                _str(g["y_edges"].attrs.get("units")) if "y_edges" in g else "",
                get("n"), get("converged"), get("p_converged"), get("ci_low"), get("ci_high"),
                conf, get("n_rows"), get("converged_rows"))
    if "trajectories" in f:
        _read_trajectories(r, f["trajectories"])
    _finish(r)
    return r


def _read_trajectories(r, g):
    """/trajectories: one DataFrame per kept row (columns t, omega_rel_x.., torque_x.., ...;
    attrs units, description and the group's attributes under "group")."""
    r.trajectories_attrs = _attrs(g)
    rows = g["rows"][()] if "rows" in g else []
    for row in rows:
        name = f"row_{int(row)}"
        if name not in g:
            raise InvalidResults(f"{r.path}: /trajectories lists row {int(row)} but has no "
                                 f"group {name}; the file is damaged")
        sub = g[name]
        arrays = {}
        for k, ds in sub.items():
            if isinstance(ds, h5py.Dataset):
                arrays[k] = (ds[()], _attrs(ds))
        df = _table(sub)
        df = df[["t"] + [c for c in df.columns if c != "t"]] if "t" in df.columns else df
        units = {}
        for k, (_a, attrs) in arrays.items():
            for c in expand_columns(k, _a):
                units[c] = attrs.get("units", "")
        df.attrs["units"] = units
        df.attrs["group"] = _attrs(sub)
        r.trajectories[int(row)] = df
        r._trajectory_arrays[int(row)] = arrays


def _finish(r):
    r.samples = _samples_frame(r)
    r.summary = r.outcome_table()
    r.summary.attrs.update(r.summary_attrs)


def open(path):  # noqa: A001 - the package's entry point is basin.open
    """Opens a results file (HDF5, docs/RESULTS.md) or the `.partial` journal of an unfinished
    study (samples only: no tables; Results.partial is True). Raises InvalidResults for a
    missing file or one that is neither."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InvalidResults(f"{path}: no such file")
    if not os.path.isfile(path):
        raise InvalidResults(f"{path}: not a regular file")
    with builtins_open(path, "rb") as fh:
        magic = fh.read(8)
    if magic == b"BASINJNL":
        r = journal.read(path, Results)
        _finish(r)
        return r
    return _read_h5(path)


import builtins as _builtins  # noqa: E402

builtins_open = _builtins.open
