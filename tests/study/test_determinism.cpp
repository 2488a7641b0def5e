// Reproducibility of a study (docs/MODEL.md#reproducibility): a sample's draws and its run depend
// only on (config, seed, index), so /samples must be bit-identical whatever the thread count, the
// rows per task (which changes the completion order) or the total number of samples. Every dataset
// of /samples is compared as raw bytes, so NaN payloads and signed zeros count too.
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "io/results_file.hpp"
#include "perturb/registry.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_determinism") {}
};

StudyConfig study(const std::string& name) {
  return read_study_config(std::string(BASIN_TEST_DATA) + "/studies/" + name);
}

// Runs a whole study into `path` and checks that it completed.
void run_to(const StudyConfig& cfg, const std::string& path, int threads,
            std::optional<std::uint64_t> samples = std::nullopt, std::size_t chunk = 0) {
  RunnerOptions opt;
  opt.output = path;
  opt.threads = threads;
  opt.samples = samples;
  opt.chunk = chunk;
  opt.quiet = true;
  const RunnerReport rep = run_study(cfg, opt);
  REQUIRE_FALSE(rep.interrupted);
  REQUIRE(rep.rows_done == rep.rows_total);
  REQUIRE(rep.rows_run_now == rep.rows_total);
  REQUIRE(fs::exists(path));
  REQUIRE_FALSE(fs::exists(path + ".partial"));
}

// One dataset of /samples: its shape and its values as raw bytes.
struct Dataset {
  std::vector<std::size_t> shape;
  bool integer = false;
  std::vector<unsigned char> bytes;
  std::size_t row_bytes = 0;  // bytes of one row (the first dimension is the row)
};

bool integer_field(const std::string& name) {
  for (const SampleField& f : sample_fields())
    if (std::string(f.group) == "samples" && f.name == name)
      return f.file != SampleField::FileType::f64;
  // What the perturbations record is stored as doubles.
  for (const PerturbationKind* k : perturbation_kinds())
    for (const RecordedField& f : k->recorded())
      if (f.name == name) return false;
  FAIL("/samples/" << name << " is not a field of sample_fields()");
  return false;
}

template <class T>
std::vector<unsigned char> raw(const std::vector<T>& v) {
  std::vector<unsigned char> b(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(b.data(), v.data(), b.size());
  return b;
}

// Every dataset of /samples, read with the project's reader.
std::map<std::string, Dataset> read_samples(const std::string& path) {
  const ResultsReader r(path);
  REQUIRE(r.complete());
  std::map<std::string, Dataset> out;
  for (const std::string& name : r.list("/samples")) {
    if (is_samples_scale(name)) continue;  // run, xyz, xyz_col: labels, not fields
    const std::string ds = "/samples/" + name;
    Dataset d;
    d.shape = r.shape(ds);
    REQUIRE_FALSE(d.shape.empty());
    REQUIRE(d.shape[0] == r.n_rows());
    d.integer = integer_field(name);
    d.bytes = d.integer ? raw(r.read_i64(ds)) : raw(r.read_f64(ds));
    d.row_bytes = d.shape[0] ? d.bytes.size() / d.shape[0] : 0;
    out.emplace(name, std::move(d));
  }
  return out;
}

// The datasets docs/RESULTS.md requires of every study (and of a sweep), so that a comparison of
// "every dataset" cannot pass by comparing none.
void require_layout(const std::map<std::string, Dataset>& s, bool sweep) {
  std::vector<std::string> want = {
      "alpha0",  "beta0",   "omega_rel0",      "inertia",     "model_inertia", "K",
      "kd",      "outcome", "t_settle",        "t_end",       "err_n_final",   "err_m_final",
      "V0",      "V_final", "invariant_drift", "alpha_final", "beta_final",    "omega_rel_final",
      "n_steps", "n_rhs"};
  if (sweep) want.emplace_back("sweep_index");
  for (const auto& w : want) {
    INFO("/samples/" << w);
    CHECK(s.count(w) == 1);
  }
}

// Checks that two files hold the same /samples datasets, bit for bit.
void require_same_samples(const std::string& a, const std::string& b, bool sweep) {
  const auto sa = read_samples(a);
  const auto sb = read_samples(b);
  require_layout(sa, sweep);
  std::set<std::string> na, nb;
  for (const auto& [k, v] : sa) na.insert(k);
  for (const auto& [k, v] : sb) nb.insert(k);
  REQUIRE(na == nb);
  for (const auto& [name, da] : sa) {
    INFO("/samples/" << name);
    const Dataset& db = sb.at(name);
    REQUIRE(da.shape == db.shape);
    CHECK(da.bytes == db.bytes);
  }
}

// The number of distinct values in a dataset's rows, to show that the study is not degenerate
// (identical rows would hide a draw that ignored the index).
std::size_t distinct_rows(const Dataset& d) {
  std::set<std::vector<unsigned char>> rows;
  for (std::size_t r = 0; r < d.shape[0]; ++r)
    rows.emplace(d.bytes.begin() + static_cast<std::ptrdiff_t>(r * d.row_bytes),
                 d.bytes.begin() + static_cast<std::ptrdiff_t>((r + 1) * d.row_bytes));
  return rows.size();
}

}  // namespace

TEST_CASE("1 thread and 2 threads give identical /samples, whatever the rows per task",
          "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("dispersed.toml");
  run_to(cfg, tmp.file("t1.h5"), 1);
  run_to(cfg, tmp.file("t2.h5"), 2);
  // Three rows per task (300 is not a multiple of 8 tasks in flight) reorders completion.
  run_to(cfg, tmp.file("t2c3.h5"), 2, std::nullopt, 3);

  const auto s = read_samples(tmp.file("t1.h5"));
  REQUIRE(s.at("outcome").shape[0] == cfg.samples);
  // Every random stream varies from sample to sample, and the outcomes are mixed.
  for (const char* name : {"alpha0", "omega_rel0", "inertia", "K", "kd"}) {
    INFO(name);
    CHECK(distinct_rows(s.at(name)) > cfg.samples / 3);
  }
  CHECK(distinct_rows(s.at("model_inertia")) == 3);  // a choice of three values
  CHECK(distinct_rows(s.at("outcome")) >= 2);

  require_same_samples(tmp.file("t1.h5"), tmp.file("t2.h5"), false);
  require_same_samples(tmp.file("t1.h5"), tmp.file("t2c3.h5"), false);
}

TEST_CASE("1 thread and 2 threads give identical /samples with sampled control and noise",
          "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("hardware.toml");
  run_to(cfg, tmp.file("t1.h5"), 1);
  run_to(cfg, tmp.file("t2.h5"), 2, std::nullopt, 3);
  const auto s = read_samples(tmp.file("t1.h5"));
  // The drawn limit and bias vary per sample, and are recorded.
  CHECK(distinct_rows(s.at("actuator_torque_max")) == cfg.samples);
  CHECK(distinct_rows(s.at("sensor_rate_bias")) == cfg.samples);
  require_same_samples(tmp.file("t1.h5"), tmp.file("t2.h5"), false);
}

TEST_CASE("1 thread and 2 threads give identical /samples with [correlation]",
          "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("correlated.toml");
  REQUIRE(cfg.correlation);
  run_to(cfg, tmp.file("t1.h5"), 1);
  run_to(cfg, tmp.file("t2.h5"), 2, std::nullopt, 3);
  const auto s = read_samples(tmp.file("t1.h5"));
  for (const char* name : {"inertia", "model_inertia", "K", "kd", "omega_rel0"}) {
    INFO(name);
    CHECK(distinct_rows(s.at(name)) == cfg.samples);
  }
  require_same_samples(tmp.file("t1.h5"), tmp.file("t2.h5"), false);
}

TEST_CASE("1 thread and 2 threads give identical /samples with a sweep", "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("sweep.toml");
  REQUIRE(cfg.sweep);
  run_to(cfg, tmp.file("t1.h5"), 1);
  run_to(cfg, tmp.file("t2.h5"), 2, std::nullopt, 5);
  require_same_samples(tmp.file("t1.h5"), tmp.file("t2.h5"), true);

  // Rows are sweep-major: row r is sample r % samples of sweep value r / samples.
  const ResultsReader r(tmp.file("t1.h5"));
  const auto sweep_index = r.read_i64("/samples/sweep_index");
  const auto index = r.read_i64("/samples/index");
  const std::size_t n_sweep = cfg.sweep->values.size();
  REQUIRE(sweep_index.size() == cfg.samples * n_sweep);
  for (std::size_t row = 0; row < sweep_index.size(); ++row) {
    INFO("row " << row);
    REQUIRE(sweep_index[row] == static_cast<std::int64_t>(row / cfg.samples));
    REQUIRE(index[row] == static_cast<std::int64_t>(row % cfg.samples));
  }
  // The sweep changes what it sweeps (K = K_rel · max principal moment) and nothing the
  // sample draws from its own streams: the initial attitude of sample i is the same in every
  // sweep row.
  const auto K = r.read_f64("/samples/K");
  const auto alpha0 = r.read_f64("/samples/alpha0");
  for (std::size_t i = 0; i < cfg.samples; ++i)
    for (std::size_t s = 1; s < n_sweep; ++s) {
      INFO("sample " << i << ", sweep row " << s);
      CHECK(K[s * cfg.samples + i] != K[i]);
      CHECK(std::memcmp(&alpha0[3 * (s * cfg.samples + i)], &alpha0[3 * i], 3 * sizeof(double)) ==
            0);
    }
}

TEST_CASE("raising --samples from 500 to 1000 keeps the first 500 rows", "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("dispersed.toml");
  run_to(cfg, tmp.file("n500.h5"), 2, 500);
  run_to(cfg, tmp.file("n1000.h5"), 2, 1000);
  const auto a = read_samples(tmp.file("n500.h5"));
  const auto b = read_samples(tmp.file("n1000.h5"));
  require_layout(a, false);
  REQUIRE(a.size() == b.size());
  for (const auto& [name, da] : a) {
    INFO("/samples/" << name);
    REQUIRE(b.count(name) == 1);
    const Dataset& db = b.at(name);
    REQUIRE(da.shape[0] == 500);
    REQUIRE(db.shape[0] == 1000);
    REQUIRE(std::equal(da.shape.begin() + 1, da.shape.end(), db.shape.begin() + 1, db.shape.end()));
    REQUIRE(da.row_bytes == db.row_bytes);
    CHECK(std::memcmp(da.bytes.data(), db.bytes.data(), 500 * da.row_bytes) == 0);
  }
  // The 500 new rows are new samples, not copies of the first ones.
  const Dataset& alpha0 = b.at("alpha0");
  CHECK(distinct_rows(alpha0) == 1000);
}

TEST_CASE("raising --samples of a sweep keeps every sample of every sweep row",
          "[study][determinism]") {
  const Scratch tmp;
  const StudyConfig cfg = study("sweep.toml");
  const std::uint64_t n1 = 40, n2 = 70;
  run_to(cfg, tmp.file("a.h5"), 2, n1);
  run_to(cfg, tmp.file("b.h5"), 2, n2);
  const auto a = read_samples(tmp.file("a.h5"));
  const auto b = read_samples(tmp.file("b.h5"));
  require_layout(a, true);
  const std::size_t n_sweep = cfg.sweep->values.size();
  for (const auto& [name, da] : a) {
    INFO("/samples/" << name);
    REQUIRE(b.count(name) == 1);
    const Dataset& db = b.at(name);
    REQUIRE(da.row_bytes == db.row_bytes);
    for (std::size_t s = 0; s < n_sweep; ++s) {
      INFO("sweep row " << s);
      // Sample i of sweep row s is row s·n + i.
      CHECK(std::memcmp(da.bytes.data() + s * n1 * da.row_bytes,
                        db.bytes.data() + s * n2 * db.row_bytes, n1 * da.row_bytes) == 0);
    }
  }
}

TEST_CASE("the comparison is not vacuous: another seed gives other /samples",
          "[study][determinism]") {
  const Scratch tmp;
  StudyConfig cfg = study("dispersed.toml");
  run_to(cfg, tmp.file("a.h5"), 2, 30);
  cfg.seed += 1;
  run_to(cfg, tmp.file("b.h5"), 2, 30);
  const auto a = read_samples(tmp.file("a.h5"));
  const auto b = read_samples(tmp.file("b.h5"));
  for (const char* name : {"alpha0", "beta0", "omega_rel0", "inertia", "K", "kd", "t_end"}) {
    INFO(name);
    CHECK(a.at(name).bytes != b.at(name).bytes);
  }
}
