// Kept time series ([output] trajectories; docs/RESULTS.md#trajectories): a study keeping its 20
// worst runs by err_n_rms_window stores exactly those 20 rows, each a self-describing group whose
// last point is its /samples record's final state bit for bit; the file is the same on 1 and 2
// threads and after a resume; a row list with a uniform grid keeps those rows on that grid; an
// outcome selection keeps the runs of that outcome; a bad selection is refused, naming the key.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <numeric>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "io/results_file.hpp"
#include "study/plan.hpp"
#include "study/runner.hpp"
#include "support/scratch.hpp"

namespace fs = std::filesystem;
using namespace basin;

namespace {

struct Scratch : test::Scratch {
  Scratch() : test::Scratch("basin_kept") {}
};

// tests/data/studies/hardware.toml (sampled control, a delay, sensor noise, torque limits) with
// `samples` runs and the given [output] section.
StudyConfig hardware(std::uint64_t samples, const std::string& output) {
  const StudyConfig base =
      read_study_config(std::string(BASIN_TEST_DATA) + "/studies/hardware.toml");
  std::string text = base.source_text;
  const std::string from = "samples = 40";
  text.replace(text.find(from), from.size(), "samples = " + std::to_string(samples));
  return parse_study_config(text + "\n[output]\n" + output + "\n", base.source_path);
}

RunnerReport run_to(const StudyConfig& cfg, const std::string& path, int threads,
                    const RowExecutor* execute = nullptr, bool resume = false) {
  RunnerOptions opt;
  opt.output = path;
  opt.threads = threads;
  opt.quiet = true;
  opt.resume = resume;
  const StudyPlan plan = plan_study(cfg, opt);
  return execute ? run_study(plan, opt, *execute) : run_study(plan, opt);
}

std::vector<unsigned char> bytes_of(const std::vector<double>& v) {
  std::vector<unsigned char> b(v.size() * sizeof(double));
  if (!v.empty()) std::memcpy(b.data(), v.data(), b.size());
  return b;
}

// Every dataset of /trajectories as raw bytes, in name order.
std::vector<std::vector<unsigned char>> kept_bytes(const ResultsReader& r) {
  std::vector<std::vector<unsigned char>> out;
  const std::vector<std::int64_t> rows = r.read_i64("/trajectories/rows");
  for (const std::int64_t row : rows) {
    const std::string g = "/trajectories/row_" + std::to_string(row);
    for (const std::string& name : r.list(g)) out.push_back(bytes_of(r.read_f64(g + "/" + name)));
  }
  return out;
}

// The last point of a kept series equals its /samples record's final state, bit for bit.
void check_final_state(const ResultsReader& r, std::int64_t row) {
  INFO("row " << row);
  const std::string g = "/trajectories/row_" + std::to_string(row);
  const auto u = static_cast<std::uint64_t>(row);
  const std::vector<double> t = r.read_f64(g + "/t");
  REQUIRE(!t.empty());
  CHECK(bytes_of({t.back()}) == bytes_of(r.read_rows_f64("/samples/t_end", u, 1)));
  for (const char* name : {"omega_rel", "alpha", "beta"}) {
    const std::vector<double> v = r.read_f64(g + "/" + name);
    REQUIRE(v.size() == 3 * t.size());
    const std::vector<double> last(v.end() - 3, v.end());
    CHECK(bytes_of(last) ==
          bytes_of(r.read_rows_f64(std::string("/samples/") + name + "_final", u, 1)));
  }
  CHECK(r.attr_int(g, "index") == r.read_rows_i64("/samples/index", u, 1)[0]);
  CHECK(r.attr_int(g, "points") == static_cast<std::int64_t>(t.size()));
  CHECK(r.attr_string(g + "/torque", "units") == "N*m");
  CHECK(r.attr_string(g + "/omega_rel_meas", "units") == "rad/s");
  CHECK(r.shape(g + "/torque") == std::vector<std::size_t>{t.size(), 3});
  CHECK_FALSE(r.exists(g + "/H"));  // a rigid plant has no wheels
}

}  // namespace

TEST_CASE("a study keeps its 20 worst runs, re-simulated bit for bit", "[study][trajectories]") {
  const Scratch dir;
  const StudyConfig cfg =
      hardware(60, "trajectories = { select = \"worst 20 by err_n_rms_window\" }");
  const std::string one = dir.file("one.h5"), two = dir.file("two.h5");
  REQUIRE_FALSE(run_to(cfg, one, 1).interrupted);
  REQUIRE_FALSE(run_to(cfg, two, 2).interrupted);
  const ResultsReader r(one);
  REQUIRE(r.exists("/trajectories"));
  const std::vector<std::int64_t> rows = r.read_i64("/trajectories/rows");
  REQUIRE(rows.size() == 20);
  CHECK(r.attr_int("/trajectories", "kept") == 20);
  CHECK(r.attr_string("/trajectories", "select") == "worst 20 by err_n_rms_window");
  // The 20 largest err_n_rms_window, largest first (ties to the lower row).
  const std::vector<double> e = r.read_f64("/samples/err_n_rms_window");
  std::vector<std::int64_t> order(e.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::int64_t a, std::int64_t b) { return e[a] > e[b]; });
  order.resize(20);
  CHECK(rows == order);
  for (const std::int64_t row : rows) check_final_state(r, row);
  // The torque is held between switches: a series has far fewer distinct torques than points.
  const std::vector<double> M =
      r.read_f64("/trajectories/row_" + std::to_string(rows[0]) + "/torque");
  std::size_t changes = 0;
  for (std::size_t i = 3; i < M.size(); i += 3) changes += M[i] != M[i - 3];
  CHECK(changes < M.size() / 3);
  CHECK(M[0] == 0.0);  // before the delay
  // 1 and 2 threads write the same series.
  CHECK(kept_bytes(r) == kept_bytes(ResultsReader(two)));
}

TEST_CASE("a resumed study keeps the same trajectories", "[study][trajectories]") {
  const Scratch dir;
  const StudyConfig cfg = hardware(30, "trajectories = { select = \"best 4 by t_settle\" }");
  const std::string straight = dir.file("straight.h5"), resumed = dir.file("resumed.h5");
  REQUIRE_FALSE(run_to(cfg, straight, 2).interrupted);
  // The first run journals half the rows and halts; the resume runs the rest and writes.
  const RowExecutor half = [](const RunContext& c) {
    const Batch b = run_range(c.plan, c.plan.rows.global(0, c.plan.rows.size() / 2), nullptr);
    c.journal.append(b.records.data(), b.records.size());
    return true;
  };
  CHECK(run_to(cfg, resumed, 2, &half).interrupted);
  CHECK_FALSE(fs::exists(resumed));
  REQUIRE_FALSE(run_to(cfg, resumed, 2, nullptr, true).interrupted);
  const ResultsReader a(straight), b(resumed);
  CHECK(a.read_i64("/trajectories/rows") == b.read_i64("/trajectories/rows"));
  CHECK(a.read_i64("/trajectories/rows").size() == 4);
  CHECK(kept_bytes(a) == kept_bytes(b));
}

TEST_CASE("a row list on a uniform grid, and an outcome selection", "[study][trajectories]") {
  const Scratch dir;
  {
    const std::string p = dir.file("rows.h5");
    REQUIRE_FALSE(
        run_to(hardware(20, "trajectories = { select = \"rows 3, 17,5\", dt = 0.5 }"), p, 2)
            .interrupted);
    const ResultsReader r(p);
    CHECK(r.read_i64("/trajectories/rows") == std::vector<std::int64_t>{3, 5, 17});
    for (const std::int64_t row : {3, 5, 17}) {
      check_final_state(r, row);
      const std::string g = "/trajectories/row_" + std::to_string(row);
      const std::vector<double> t = r.read_f64(g + "/t");
      CHECK(r.attr_string(g, "grid") == "uniform");
      CHECK(t[1] == 0.5);
      CHECK(t.size() == static_cast<std::size_t>(
                            std::floor(r.read_rows_f64("/samples/t_end", row, 1)[0] / 0.5) + 1 +
                            (std::fmod(r.read_rows_f64("/samples/t_end", row, 1)[0], 0.5) != 0)));
    }
  }
  {
    const std::string p = dir.file("converged.h5");
    REQUIRE_FALSE(
        run_to(hardware(20, "trajectories = { select = \"converged\" }"), p, 2).interrupted);
    const ResultsReader r(p);
    const std::vector<std::int64_t> oc = r.read_i64("/samples/outcome");
    std::vector<std::int64_t> want;
    for (std::size_t i = 0; i < oc.size(); ++i)
      if (oc[i] == 0) want.push_back(static_cast<std::int64_t>(i));
    CHECK(!want.empty());
    CHECK(r.read_i64("/trajectories/rows") == want);
    CHECK(r.attr_int("/trajectories", "matched") == static_cast<std::int64_t>(want.size()));
  }
}

TEST_CASE("a bad trajectory selection is refused, naming the key", "[config][trajectories]") {
  const auto refused = [](const std::string& output, const std::string& says) {
    INFO(output);
    try {
      hardware(20, output);
      FAIL("accepted");
    } catch (const ConfigError& e) {
      const std::string what = e.what();
      INFO(what);
      CHECK(what.find("output.trajectories") != std::string::npos);
      CHECK(what.find(says) != std::string::npos);
    }
  };
  refused("trajectories = { select = \"worst 20 by err_n_rms_windw\" }",
          "did you mean `err_n_rms_window`");
  refused("trajectories = { select = \"worst 0 by t_settle\" }", "count of runs");
  refused("trajectories = { select = \"worst 500 by t_settle\" }", "count of runs");
  refused("trajectories = { select = \"worst 5 of t_settle\" }", "not a ranking");
  refused("trajectories = { select = \"rows 3,x\" }", "not a row number");
  refused("trajectories = { select = \"faild\" }", "did you mean `failed`");
  refused("trajectories = { select = \"failed\", dt = 0.0001 }", "at most 100000");
  refused("trajectories = { select = \"failed\", every = 1 }", "every");
  refused("trajectories = { dt = 1 }", "needs `select`");
  refused("trajectories = \"failed\"", "expected");
  // A row past the study's end is refused when the study is planned, before any run.
  RunnerOptions opt;
  opt.output = "unused.h5";
  CHECK_THROWS_AS(plan_study(hardware(20, "trajectories = { select = \"rows 20\" }"), opt),
                  ConfigError);
}
