// basin._core: the engine in-process for Python (docs/PYTHON.md). Thin: each function parses a
// study, calls the engine function that `basin run`, `basin replay` and `basin equilibria` call,
// and converts the result to Python objects. The package (python/basin/) wraps these into
// DataFrames; use basin.simulate/trajectory/equilibria rather than this module directly.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "model/keywords.hpp"
#include "study/falsify.hpp"
#include "study/falsify_output.hpp"
#include "study/rare_events.hpp"
#include "study/sample.hpp"
#include "study/trajectory.hpp"

namespace py = pybind11;

namespace {

using namespace basin;

// `user`: a study a user gives (a TOML file or text), checked with every rule `basin run`
// applies (the units of an SI orbit's defaults, a target, not empty); else a config stored in
// a results file, read as `basin replay` reads it.
StudyConfig parse(const std::string& toml_text, const std::string& source, bool user = false) {
  return user ? parse_user_study_config(toml_text, source) : parse_study_config(toml_text, source);
}

// A stored config with its case table ([cases] file) attached from the results file `results`
// that holds it, as `basin replay` attaches it ("" for a study file or text).
StudyConfig parse_run(const std::string& toml_text, const std::string& source, bool user,
                      const std::string& results) {
  StudyConfig cfg = parse(toml_text, source, user);
  if (!results.empty() && !cfg.cases_file.empty()) attach_stored_cases(ResultsReader(results), cfg);
  return cfg;
}

// The configuration of one sweep row, with the row checked against the study.
StudyConfig row_config(const StudyConfig& cfg, std::size_t sweep_index) {
  if (sweep_index >= sweep_count(cfg))
    throw py::index_error("sweep_index " + std::to_string(sweep_index) +
                          " out of range: the study has " + std::to_string(sweep_count(cfg)) +
                          " sweep rows");
  return config_for_sweep(cfg, sweep_index);
}

// A record as {field name: value}, with exactly the /samples fields the study's file has and
// their file shapes: a scalar, a (3,) array or a (3, 3) array.
py::dict record_dict(const RunRecord& rec, const StudyConfig& cfg) {
  std::vector<SampleField> fields = sample_fields();
  const std::vector<SampleField> pf = perturbation_fields(cfg);
  fields.insert(fields.end(), pf.begin(), pf.end());
  py::dict d;
  const auto* base = reinterpret_cast<const unsigned char*>(&rec);
  for (const SampleField& f : fields) {
    if (std::string(f.group) != "samples") continue;
    if (!field_stored(f, cfg.gyrostat, cfg.sweep.has_value(), sampled_target(cfg))) continue;
    const unsigned char* p = base + f.offset;
    auto scalar = [&](std::size_t k) -> py::object {
      switch (f.mem) {
        case SampleField::MemType::f64: {
          double v;
          std::memcpy(&v, p + k * sizeof v, sizeof v);
          return py::float_(v);
        }
        case SampleField::MemType::i32: {
          std::int32_t v;
          std::memcpy(&v, p + k * sizeof v, sizeof v);
          return py::int_(v);
        }
        case SampleField::MemType::i64: {
          std::int64_t v;
          std::memcpy(&v, p + k * sizeof v, sizeof v);
          return py::int_(v);
        }
        case SampleField::MemType::u64: {
          std::uint64_t v;
          std::memcpy(&v, p + k * sizeof v, sizeof v);
          return py::int_(v);
        }
      }
      return py::none();
    };
    if (f.width == 1) {
      d[f.name] = scalar(0);
      continue;
    }
    if (f.mem != SampleField::MemType::f64)
      throw std::logic_error(std::string("vector field of an integer type: ") + f.name);
    std::vector<py::ssize_t> shape;
    if (f.width == 9)
      shape = {3, 3};
    else
      shape = {static_cast<py::ssize_t>(f.width)};
    py::array_t<double> a(shape);
    std::memcpy(a.mutable_data(), p, f.width * sizeof(double));
    d[f.name] = a;
  }
  return d;
}

py::dict simulate(const std::string& toml_text, const std::string& source, std::uint64_t index,
                  std::size_t sweep_index, bool user, const std::string& results) {
  const StudyConfig cfg = parse_run(toml_text, source, user, results);
  const StudyConfig row = row_config(cfg, sweep_index);
  RunRecord rec;
  {
    py::gil_scoped_release release;
    rec = run_sample(row, sweep_index, index);
  }
  return record_dict(rec, cfg);
}

py::dict trajectory(const std::string& toml_text, const std::string& source, std::uint64_t index,
                    std::size_t sweep_index, double dt, bool steps_only, bool user,
                    const std::string& results) {
  const StudyConfig cfg = parse_run(toml_text, source, user, results);
  const StudyConfig row = row_config(cfg, sweep_index);
  std::vector<TrajectoryPoint> steps, grid;
  RunRecord rec;
  {
    py::gil_scoped_release release;
    rec = run_sample_trajectory(row, sweep_index, index,
                                [&](const TrajectoryPoint& p) { steps.push_back(p); });
    grid = steps_only ? steps : resample_uniform(row, index, steps, dt);
  }
  const auto n = static_cast<py::ssize_t>(grid.size());
  py::dict cols;
  auto column = [&](const char* name, auto get) {
    py::array_t<double> a(n);
    double* out = a.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) out[i] = get(grid[static_cast<std::size_t>(i)]);
    cols[name] = a;
  };
  column("t", [](const TrajectoryPoint& p) { return p.t; });
  const char* xyz[3] = {"x", "y", "z"};
  const char* state_names[4] = {"omega_rel", "alpha", "beta", "H"};
  for (std::size_t v = 0; v < 4; ++v)
    for (std::size_t i = 0; i < 3; ++i)
      column((std::string(state_names[v]) + "_" + xyz[i]).c_str(),
             [=](const TrajectoryPoint& p) { return p.x[3 * v + i]; });
  column("nu", [](const TrajectoryPoint& p) { return p.nu; });
  column("V", [](const TrajectoryPoint& p) { return p.V; });
  column("err_n", [](const TrajectoryPoint& p) { return p.err_n; });
  column("err_m", [](const TrajectoryPoint& p) { return p.err_m; });
  const std::pair<const char*, Vec3 TrajectoryPoint::*> controls[4] = {
      {"torque_", &TrajectoryPoint::torque},
      {"omega_rel_meas_", &TrajectoryPoint::omega_rel_meas},
      {"alpha_meas_", &TrajectoryPoint::alpha_meas},
      {"beta_meas_", &TrajectoryPoint::beta_meas}};
  for (const auto& [prefix, member] : controls)
    for (int i = 0; i < 3; ++i)
      column((std::string(prefix) + xyz[i]).c_str(),
             [=](const TrajectoryPoint& p) { return (p.*member)[i]; });
  py::dict result;
  result["columns"] = cols;
  result["record"] = record_dict(rec, cfg);
  result["n_steps"] = steps.size();
  result["omega0"] = row.omega0;
  return result;
}

py::list equilibria(const std::string& toml_text, const std::string& source,
                    std::size_t sweep_index, int starts, std::uint64_t seed, bool user) {
  const StudyConfig cfg = parse(toml_text, source, user);
  const StudyConfig row = row_config(cfg, sweep_index);
  const RunInput in = nominal_input(row);
  EquilibriaOptions opt;
  opt.starts = starts;
  opt.seed = seed;
  EquilibriaReport r;
  {
    py::gil_scoped_release release;
    r = find_equilibria(in.plant, in.control, opt, in.perturbations);
  }
  py::list out;
  auto vec3 = [](const Vec3& v) {
    py::array_t<double> a(3);
    for (int i = 0; i < 3; ++i) a.mutable_data()[i] = v[i];
    return a;
  };
  for (const Equilibrium& e : r.equilibria) {
    py::dict d;
    d["alpha"] = vec3(e.alpha);
    d["beta"] = vec3(e.beta);
    d["U"] = e.U;
    d["morse_index"] = e.morse_index;
    d["n_unstable"] = e.n_unstable;
    d["n_stable"] = e.n_stable;
    d["n_neutral"] = e.n_neutral;
    d["is_target"] = e.is_target;
    d["residual"] = e.residual;
    d["degenerate"] = e.degenerate;
    d["target_distance"] = e.target_distance;
    d["eigenvalues"] = e.eigenvalues;
    d["sweep_index"] = sweep_index;
    out.append(d);
  }
  return out;
}

// The byte layout of a RunRecord (the journal stores records raw): one (name, offset, type,
// width, units, description) per /samples field of the study, so that python/basin/journal.py
// reads a `.partial` journal with the engine's own field table instead of a copy of it.
py::list record_layout(const std::string& toml_text, const std::string& source) {
  const StudyConfig cfg = parse(toml_text, source);
  std::vector<SampleField> fields = sample_fields();
  const std::vector<SampleField> pf = perturbation_fields(cfg);
  fields.insert(fields.end(), pf.begin(), pf.end());
  py::list out;
  for (const SampleField& f : fields) {
    if (std::string(f.group) != "samples") continue;
    if (!field_stored(f, cfg.gyrostat, cfg.sweep.has_value(), sampled_target(cfg))) continue;
    const char* type = f.mem == SampleField::MemType::f64   ? "<f8"
                       : f.mem == SampleField::MemType::i32 ? "<i4"
                       : f.mem == SampleField::MemType::i64 ? "<i8"
                                                            : "<u8";
    out.append(py::make_tuple(f.name, f.offset, type, f.width, f.units, f.description));
  }
  return out;
}

// The checksums a journal stores after its records (io/journal.hpp: record_digest keyed by the
// header's config text and seed), of the records in `data` (whole records of record_bytes
// each) at rows first_row, first_row + 1, ...: python/basin/journal.py verifies a format-4
// journal with the engine's own digest instead of a copy of it.
py::array_t<std::uint64_t> journal_record_digests(const std::string& config_text,
                                                  std::uint64_t seed, std::uint64_t first_row,
                                                  const py::bytes& data) {
  const std::string bytes = data;
  const std::size_t n = bytes.size() / sizeof(RunRecord);
  const RecordKey key = record_key(config_text, seed);
  py::array_t<std::uint64_t> out(static_cast<py::ssize_t>(n));
  std::uint64_t* d = out.mutable_data();
  for (std::size_t i = 0; i < n; ++i)
    d[i] =
        record_digest(key, first_row + i, bytes.data() + i * sizeof(RunRecord), sizeof(RunRecord));
  return out;
}

// A table (model/table.hpp) as {"columns": {name: array of its shape}, "units": {name: units},
// "attrs": {name: value}}.
py::dict table_dict(const Table& t) {
  py::dict columns, units, attrs;
  for (const Column& c : t.columns) {
    std::vector<py::ssize_t> shape(c.shape.begin(), c.shape.end());
    if (shape.empty())
      shape = {static_cast<py::ssize_t>(c.is_integer() ? c.i64.size() : c.f64.size())};
    if (c.is_integer()) {
      py::array_t<std::int64_t> a(shape);
      std::copy(c.i64.begin(), c.i64.end(), a.mutable_data());
      columns[py::str(c.name)] = a;
    } else {
      py::array_t<double> a(shape);
      std::copy(c.f64.begin(), c.f64.end(), a.mutable_data());
      columns[py::str(c.name)] = a;
    }
    units[py::str(c.name)] = c.units;
  }
  for (const Attr& a : t.attrs)
    std::visit([&](const auto& v) { attrs[py::str(a.name)] = v; }, a.value);
  py::dict d;
  d["columns"] = columns;
  d["units"] = units;
  d["attrs"] = attrs;
  return d;
}

// `basin falsify` in-process: the same overrides, checks, search, /falsify table and worst-design
// study (study/falsify_output.hpp) as the command. `overrides` holds [falsify] keys.
py::dict falsify_study(const std::string& toml_text, const std::string& source,
                       const py::dict& overrides, int threads, bool quiet,
                       const std::string& study_name) {
  const StudyConfig cfg = parse(toml_text, source, /*user=*/true);
  if (!is_study_name(study_name))
    throw ConfigError("study_name \"" + study_name +
                      "\": not a study name (1 to 200 letters, digits, '_', '.' and '-')");
  FalsifyOverrides o;
  for (const auto& [k, v] : overrides) {
    const std::string key = py::str(k);
    if (v.is_none()) continue;
    if (key == "configs")
      o.configs = v.cast<std::uint64_t>();
    else if (key == "runs_per_config")
      o.runs_per_config = v.cast<std::uint64_t>();
    else if (key == "refine")
      o.refine = v.cast<std::uint64_t>();
    else if (key == "refine_designs")
      o.refine_designs = v.cast<std::uint64_t>();
    else if (key == "fresh_runs")
      o.fresh_runs = v.cast<std::uint64_t>();
    else if (key == "seed")
      o.seed = v.cast<std::uint64_t>();
    else if (key == "claim")
      o.claim = v.cast<std::string>();
    else if (key == "p")
      o.p = v.cast<double>();
    else if (key == "refine_method")
      o.refine_method = v.cast<std::string>();
    else
      throw ConfigError("falsify: no [falsify] key `" + key +
                        "` (configs, runs_per_config, refine, refine_method, refine_designs, "
                        "fresh_runs, seed, claim, p)");
  }
  check_falsify_space(cfg);
  FalsifyOptions opt;
  opt.spec = falsify_spec(cfg, o);
  opt.threads = threads;
  opt.quiet = quiet;
  FalsifyReport rep;
  {
    py::gil_scoped_release release;
    rep = basin::falsify(cfg, opt);
  }
  py::dict d = table_dict(falsify_table(rep, cfg));
  d["seconds"] = rep.seconds;
  d["worst_study"] = rep.has_worst
                         ? py::object(py::str(worst_design_study(
                               rep, cfg, study_name, "basin.falsify(" + source + ") in Python")))
                         : py::object(py::none());
  return d;
}

// basin's rare-event estimators on a limit state given in Python: g(U) on an (n, d) array of
// standard-normal points returns the n scores (failure: g >= 0). The estimators call it one
// batch at a time (every point of a level or step at once).
py::dict rare_event(const std::string& method, int dimension, const py::function& g,
                    std::uint64_t samples_per_level, std::uint64_t seed, double confidence) {
  if (dimension < 1) throw py::value_error("rare_event: dimension must be at least 1");
  if (samples_per_level < 10) throw py::value_error("rare_event: samples_per_level must be >= 10");
  if (!(confidence > 0.0 && confidence < 1.0))
    throw py::value_error("rare_event: confidence must be in (0, 1)");
  const auto d = static_cast<py::ssize_t>(dimension);
  const BatchScore score = [&](const std::vector<Point>& u, std::vector<double>& out) {
    py::array_t<double> a({static_cast<py::ssize_t>(u.size()), d});
    auto w = a.mutable_unchecked<2>();
    for (std::size_t i = 0; i < u.size(); ++i)
      for (py::ssize_t k = 0; k < d; ++k) w(static_cast<py::ssize_t>(i), k) = u[i][k];
    const py::array_t<double, py::array::c_style | py::array::forcecast> r = g(a);
    if (r.ndim() != 1 || static_cast<std::size_t>(r.shape(0)) != u.size())
      throw py::value_error("rare_event: g must return one score per point (shape (n,))");
    const auto v = r.unchecked<1>();
    for (std::size_t i = 0; i < u.size(); ++i) out[i] = v(static_cast<py::ssize_t>(i));
  };
  RareEstimate e;
  if (method == "subset_simulation") {
    SubsetOptions o;
    o.samples_per_level = samples_per_level;
    o.seed = seed;
    o.confidence = confidence;
    e = subset_simulation(dimension, score, o);
  } else if (method == "cross_entropy_is") {
    CrossEntropyOptions o;
    o.samples_per_level = samples_per_level;
    o.seed = seed;
    o.confidence = confidence;
    e = cross_entropy_is(dimension, score, o);
  } else {
    throw py::value_error(
        "rare_event: method must be \"subset_simulation\" or "
        "\"cross_entropy_is\", got \"" +
        method + "\"");
  }
  py::dict out;
  out["method"] = e.method;
  out["p"] = e.p;
  out["cov"] = e.cov;
  out["ci_low"] = e.ci_low;
  out["ci_high"] = e.ci_high;
  out["confidence"] = e.confidence;
  out["evaluations"] = e.evaluations;
  out["thresholds"] = e.thresholds;
  out["conditional"] = e.conditional;
  out["level_cov"] = e.level_cov;
  out["cov_levels"] = e.cov_levels;
  out["lineages"] = e.lineages;
  out["reached"] = e.reached;
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() =
      "basin engine bindings (use the basin package: basin.simulate, basin.trajectory, "
      "basin.equilibria)";
  m.attr("engine_version") = BASIN_VERSION;
  py::list names;
  for (int c = 0; c < kOutcomeCount; ++c) names.append(outcome_name(c));
  m.attr("outcome_names") = names;
  // ConfigError (bad study) → ValueError; other engine failures → RuntimeError.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  m.def("simulate", &simulate, py::arg("toml_text"), py::arg("source"), py::arg("index"),
        py::arg("sweep_index") = 0, py::arg("user") = true, py::arg("results") = "",
        "Runs one sample in-process; returns its record as {field: value} (the /samples row). "
        "user=True checks the study as `basin run` does; False reads it as a stored config, "
        "whose case table is attached from the results file `results`.");
  m.def("trajectory", &trajectory, py::arg("toml_text"), py::arg("source"), py::arg("index"),
        py::arg("sweep_index"), py::arg("dt"), py::arg("steps_only") = false,
        py::arg("user") = true, py::arg("results") = "",
        "Runs one sample and returns its trajectory columns on a uniform grid of step dt.");
  m.attr("record_bytes") = sizeof(RunRecord);
  m.attr("journal_version") = kJournalVersion;
  m.def("record_layout", &record_layout, py::arg("toml_text"), py::arg("source"),
        "(name, byte offset, numpy dtype, width, units, description) of every /samples field of "
        "a RunRecord of the study.");
  m.def("equilibria", &equilibria, py::arg("toml_text"), py::arg("source"),
        py::arg("sweep_index") = 0, py::arg("starts") = 500, py::arg("seed") = 1,
        py::arg("user") = true,
        "Relative equilibria of the nominal configuration of one sweep row.");
  m.def("falsify", &falsify_study, py::arg("toml_text"), py::arg("source"), py::arg("overrides"),
        py::arg("threads") = 0, py::arg("quiet") = true, py::arg("study_name") = "worst_design",
        "basin falsify in-process: {'columns', 'units', 'attrs'} of the /falsify table, "
        "'seconds', and 'worst_study' (the worst design as a ready study TOML, or None).");
  m.def("rare_event", &rare_event, py::arg("method"), py::arg("dimension"), py::arg("g"),
        py::arg("samples_per_level") = 1000, py::arg("seed") = 1, py::arg("confidence") = 0.95,
        "basin's subset simulation or cross-entropy IS of P(g(U) >= 0), U ~ N(0, I_d), g a "
        "Python function of an (n, d) array returning n scores: {'p', 'cov', 'ci_low', "
        "'ci_high', 'evaluations', 'thresholds', 'conditional', 'level_cov', 'cov_levels', "
        "'lineages', 'reached'}.");
  m.def("journal_record_digests", &journal_record_digests, py::arg("config_text"), py::arg("seed"),
        py::arg("first_row"), py::arg("data"),
        "The checksums (keyed digests) a format-4 journal stores after its records.");
}
