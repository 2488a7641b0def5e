// `basin replay` reproduces a stored record exactly (docs/MODEL.md#command-line,
// docs/MODEL.md#reproducibility). In process: every row of a results file, re-run from the config
// text stored in the file, gives a bit-identical record. Through the executable: replay exits 0 for
// converged and non-converged rows, its trajectory CSV starts at the stored initial state and ends
// at the stored final state, and a file tampered with in one stored value makes it exit 1 naming
// the field.
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "io/results_file.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_replay") {}
};

// Runs a study of tests/data/studies once per process into a scratch file and returns its
// path. The sweep study (a gain below max(A, B, C) and undamped runs) gives spurious and
// unsettled rows besides converged ones; the dispersed study draws from every random stream.
std::string results_file(const std::string& study = "sweep.toml") {
  static const Scratch dir;
  static std::map<std::string, std::string> made;
  if (const auto it = made.find(study); it != made.end()) return it->second;
  const std::string p = dir.file(study + ".h5");
  RunnerOptions opt;
  opt.output = p;
  opt.threads = 2;
  opt.quiet = true;
  opt.overwrite = true;
  const StudyConfig cfg = read_study_config(std::string(BASIN_TEST_DATA) + "/studies/" + study);
  const RunnerReport rep = run_study(cfg, opt);
  REQUIRE_FALSE(rep.interrupted);
  made.emplace(study, p);
  return p;
}

bool same_bits(const void* a, const void* b, std::size_t n) {
  return std::memcmp(a, b, n) == 0;
}

// The names of the stored /samples fields in which two records differ (bitwise).
std::vector<std::string> differing_fields(const RunRecord& a, const RunRecord& b, bool gyrostat,
                                          bool sweep) {
  std::vector<std::string> diff;
  for (const SampleField& f : sample_fields()) {
    if (std::string(f.group) != "samples") continue;
    if (f.when == SampleField::When::gyrostat && !gyrostat) continue;
    if (f.when == SampleField::When::sweep && !sweep) continue;
    const std::size_t elem = f.mem == SampleField::MemType::i32 ? 4 : 8;
    const auto* pa = reinterpret_cast<const unsigned char*>(&a) + f.offset;
    const auto* pb = reinterpret_cast<const unsigned char*>(&b) + f.offset;
    if (!same_bits(pa, pb, f.width * elem)) diff.emplace_back(f.name);
  }
  return diff;
}

// Runs a shell command; returns its exit status (or -1 if it did not exit normally).
int shell(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::string quoted(const std::string& s) {
  return "'" + s + "'";
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::size_t col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    FAIL("no column " << name << " in the trajectory CSV");
    return 0;
  }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  return out;
}

Csv read_csv(const std::string& path) {
  std::ifstream in(path);
  REQUIRE(in);
  Csv c;
  std::string line;
  REQUIRE(std::getline(in, line));
  c.header = split(line);
  while (std::getline(in, line)) {
    std::vector<double> row;
    for (const std::string& cell : split(line)) {
      char* end = nullptr;
      row.push_back(std::strtod(cell.c_str(), &end));
      REQUIRE(end != cell.c_str());
    }
    REQUIRE(row.size() == c.header.size());
    c.rows.push_back(std::move(row));
  }
  return c;
}

// Changes one double of /samples/NAME (element `elem` of row `row`) in place, by `delta`, or
// by one unit in the last place when delta is 0, with the HDF5 C API directly, so that the
// tampering does not go through the project's writer.
void tamper(const std::string& path, const std::string& name, std::uint64_t row, std::size_t elem,
            double delta) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  REQUIRE(file >= 0);
  const hid_t ds = H5Dopen2(file, ("/samples/" + name).c_str(), H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t space = H5Dget_space(ds);
  const int rank = H5Sget_simple_extent_ndims(space);
  REQUIRE(rank >= 1);
  REQUIRE(rank <= 2);
  hsize_t start[2] = {row, rank == 2 ? static_cast<hsize_t>(elem) : 0};
  hsize_t count[2] = {1, 1};
  REQUIRE(H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr) >= 0);
  const hsize_t one = 1;
  const hid_t mem = H5Screate_simple(1, &one, nullptr);
  double v = 0.0;
  REQUIRE(H5Dread(ds, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &v) >= 0);
  const double before = v;
  v = delta == 0.0 ? std::nextafter(v, kInf) : v + delta;
  REQUIRE(v != before);
  REQUIRE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, &v) >= 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(ds);
  REQUIRE(H5Fclose(file) >= 0);
}

// Rows of the file to replay through the executable: the first row of each outcome present,
// plus the first and last rows.
std::vector<std::uint64_t> rows_to_replay(const ResultsReader& r) {
  const auto outcome = r.read_i64("/samples/outcome");
  std::vector<std::uint64_t> rows = {0, outcome.size() - 1};
  for (int k = 0; k < kOutcomeCount; ++k)
    for (std::size_t i = 0; i < outcome.size(); ++i)
      if (outcome[i] == k) {
        rows.push_back(i);
        break;
      }
  return rows;
}

}  // namespace

TEST_CASE("every stored record is reproduced bit for bit from the stored config",
          "[study][replay]") {
  for (const char* study : {"sweep.toml", "dispersed.toml"}) {
    INFO("study " << study);
    const ResultsReader r(results_file(study));
    REQUIRE(r.complete());
    // The config text stored in the file is enough to redraw and rerun every sample.
    const StudyConfig cfg = parse_study_config(r.attr_string("/", "config"), "stored config");
    const std::size_t n_sweep = sweep_count(cfg);
    const std::uint64_t n = r.n_rows();
    REQUIRE(n == cfg.samples * n_sweep);
    std::vector<int> seen(kOutcomeCount, 0);
    for (std::uint64_t row = 0; row < n; ++row) {
      const RunRecord stored = r.read_record(row);
      const auto s = static_cast<std::size_t>(stored.sweep_index);
      REQUIRE(s < n_sweep);
      const RunRecord again = run_sample(config_for_sweep(cfg, s), s, stored.index);
      INFO("row " << row << " (sample " << stored.index << " of sweep row " << s << ", outcome "
                  << outcome_name(stored.out.outcome) << ")");
      const auto diff = differing_fields(stored, again, cfg.gyrostat, cfg.sweep.has_value());
      CHECK(diff.empty());
      for (const auto& d : diff) UNSCOPED_INFO("differs: " << d);
      ++seen[static_cast<std::size_t>(stored.out.outcome)];
    }
    // The file holds non-converged rows too, so replay is tested beyond the easy case.
    // (A dispersed plant with a nominal model rests off target, not at another equilibrium.)
    CHECK(seen[0] > 0);
    CHECK(seen[static_cast<std::size_t>(Outcome::spurious_equilibrium)] +
              seen[static_cast<std::size_t>(Outcome::settled_off_target)] >
          0);
    CHECK(seen[2] > 0);
  }
}

TEST_CASE("a study with [correlation] replays bit for bit", "[study][replay]") {
  // The group's normals are redrawn from (seed, sample) with the redraws until physical.
  const ResultsReader r(results_file("correlated.toml"));
  REQUIRE(r.complete());
  const StudyConfig cfg = parse_study_config(r.attr_string("/", "config"), "stored config");
  REQUIRE(cfg.correlation);
  for (std::uint64_t row = 0; row < r.n_rows(); ++row) {
    const RunRecord stored = r.read_record(row);
    const RunRecord again = run_sample(cfg, 0, stored.index);
    INFO("row " << row);
    CHECK(differing_fields(stored, again, false, false).empty());
  }
}

TEST_CASE("sampled control with sensor noise replays bit for bit", "[study][replay]") {
  // The noise of every control step is redrawn from (seed, sample, step) on replay.
  const ResultsReader r(results_file("hardware.toml"));
  REQUIRE(r.complete());
  const StudyConfig cfg = parse_study_config(r.attr_string("/", "config"), "stored config");
  const std::vector<SampleField> pf = perturbation_fields(cfg);
  REQUIRE(pf.size() >= 6);
  for (std::uint64_t row = 0; row < r.n_rows(); ++row) {
    const RunRecord stored = r.read_record(row, pf);
    const RunRecord again = run_sample(cfg, 0, stored.index);
    INFO("row " << row);
    CHECK(differing_fields(stored, again, false, false).empty());
    CHECK(same_bits(stored.perturbation, again.perturbation, sizeof(stored.perturbation)));
  }
}

TEST_CASE("basin replay reproduces rows and writes their trajectory", "[study][replay][cli]") {
  const Scratch tmp;
  const std::string file = results_file();
  const ResultsReader r(file);
  const std::vector<std::uint64_t> rows = rows_to_replay(r);
  bool non_converged = false, undamped = false;
  for (const std::uint64_t row : rows) {
    const RunRecord rec = r.read_record(row);
    INFO("row " << row << ", outcome " << outcome_name(rec.out.outcome) << ", kd " << rec.kd);
    non_converged = non_converged || rec.out.outcome != basin::Outcome::converged;
    const std::string csv = tmp.file("traj" + std::to_string(row) + ".csv");
    const std::string err = tmp.file("err" + std::to_string(row) + ".txt");
    const int rc = shell(quoted(BASIN_EXE) + " replay " + quoted(file) + " " + std::to_string(row) +
                         " --trajectory " + quoted(csv) + " --overwrite >/dev/null 2>" +
                         quoted(err));  // a row can be listed twice: the CSV is then rewritten
    INFO("stderr: " << slurp(err));
    REQUIRE(rc == 0);

    const Csv c = read_csv(csv);
    // One row at t = 0 and one after every accepted step.
    REQUIRE(c.rows.size() == static_cast<std::size_t>(rec.out.n_steps) + 1);
    const std::size_t t = c.col("t");
    for (std::size_t k = 1; k < c.rows.size(); ++k) REQUIRE(c.rows[k][t] > c.rows[k - 1][t]);
    const char* axes[3] = {"_x", "_y", "_z"};
    const auto& first = c.rows.front();
    const auto& last = c.rows.back();
    // Written with 17 significant digits, so a double survives the round trip exactly.
    CHECK(first[t] == 0.0);
    CHECK(last[t] == rec.out.t_end);
    for (int i = 0; i < 3; ++i) {
      INFO("component " << i);
      CHECK(first[c.col(std::string("omega_rel") + axes[i])] == rec.omega_rel0[i]);
      CHECK(first[c.col(std::string("alpha") + axes[i])] == rec.alpha0[i]);
      CHECK(first[c.col(std::string("beta") + axes[i])] == rec.beta0[i]);
      CHECK(last[c.col(std::string("omega_rel") + axes[i])] == rec.out.omega_rel_final[i]);
      CHECK(last[c.col(std::string("alpha") + axes[i])] == rec.out.alpha_final[i]);
      CHECK(last[c.col(std::string("beta") + axes[i])] == rec.out.beta_final[i]);
    }
    CHECK(first[c.col("V")] == rec.out.V0);
    CHECK(last[c.col("V")] == rec.out.V_final);
    CHECK(last[c.col("err_n")] == Approx(rec.out.err_n_final).margin(1e-12));
    CHECK(last[c.col("err_m")] == Approx(rec.out.err_m_final).margin(1e-12));
  }
  CHECK(non_converged);

  // An undamped row (kd = 0): V is conserved, so the run librates to the horizon.
  const auto kd = r.read_f64("/samples/kd");
  for (std::size_t row = 0; row < kd.size() && !undamped; ++row) {
    if (kd[row] != 0.0) continue;
    undamped = true;
    const RunRecord rec = r.read_record(row);
    INFO("undamped row " << row);
    CHECK(rec.out.outcome == Outcome::not_settled);
    CHECK(shell(quoted(BASIN_EXE) + " replay " + quoted(file) + " " + std::to_string(row) +
                " >/dev/null 2>&1") == 0);
  }
  CHECK(undamped);
}

TEST_CASE("basin replay exits 1 on a file tampered with in one stored value",
          "[study][replay][cli]") {
  const Scratch tmp;
  const ResultsReader r(results_file());
  const auto outcome = r.read_i64("/samples/outcome");
  std::uint64_t row = 0;
  while (row < outcome.size() && outcome[row] != 0) ++row;  // a converged row
  REQUIRE(row < outcome.size());

  struct Case {
    const char* field;
    std::size_t elem;
    double delta;
  };
  // An output (the run's end time), a component of an output vector by one unit in the last
  // place, and an input (the drawn initial attitude).
  const Case cases[] = {{"t_end", 0, 1e-6}, {"omega_rel_final", 2, 0.0}, {"alpha0", 1, 1e-9}};
  for (const Case& k : cases) {
    INFO("tampered /samples/" << k.field);
    const std::string copy = tmp.file(std::string("tampered_") + k.field + ".h5");
    fs::copy_file(results_file(), copy);
    tamper(copy, k.field, row, k.elem, k.delta);
    const std::string err = tmp.file(std::string("err_") + k.field + ".txt");
    const int rc = shell(quoted(BASIN_EXE) + " replay " + quoted(copy) + " " + std::to_string(row) +
                         " >/dev/null 2>" + quoted(err));
    const std::string msg = slurp(err);
    INFO("stderr: " << msg);
    CHECK(rc == 1);
    CHECK(msg.find(k.field) != std::string::npos);
    // Another row of the same file is untouched and still reproduces.
    CHECK(shell(quoted(BASIN_EXE) + " replay " + quoted(copy) + " " + std::to_string(row + 1) +
                " >/dev/null 2>&1") == 0);
  }
}
