// Tests of the study-config reader (docs/MODEL.md#study-config, docs/MODEL.md#failure-behaviour):
// valid studies parse into the fields they state and the defaults they omit; every invalid study in
// tests/data/invalid_configs is rejected with a message that names the file, the line and the key.
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "io/config_reader.hpp"

namespace fs = std::filesystem;
using basin::ConfigError;
using basin::Distribution;
using basin::StudyConfig;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string data_path(const std::string& rel) {
  return std::string(BASIN_TEST_DATA) + "/" + rel;
}

// The message of the ConfigError that parsing `text` throws, or "" if it does not throw.
std::string error_of(const std::string& text, const std::string& path = "inline.toml") {
  try {
    basin::parse_study_config(text, path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("full.toml: every key of a rigid study is read", "[config]") {
  const std::string path = data_path("valid_configs/full.toml");
  const StudyConfig c = basin::read_study_config(path);
  CHECK(c.source_path == path);
  CHECK(c.source_text.find("[[basin_map]]") != std::string::npos);

  CHECK(c.name == "full-study_1.v2");
  CHECK(c.samples == 2500);
  CHECK(c.seed == 1979);
  CHECK(c.confidence == Approx(0.99));
  CHECK(c.omega0 == Approx(0.5));

  CHECK_FALSE(c.gyrostat);
  CHECK(c.inertia.comp[0].is_literal());
  CHECK(c.inertia.comp[0].value == 4.0);
  CHECK(c.inertia.comp[1].kind == Distribution::Kind::uniform);
  CHECK(c.inertia.comp[1].low == 4.5);
  CHECK(c.inertia.comp[1].high == 5.5);
  CHECK(c.inertia.comp[2].kind == Distribution::Kind::normal);
  CHECK(c.inertia.comp[2].mean == 6.0);
  CHECK(c.inertia.comp[2].sigma == 0.1);
  CHECK(c.inertia.comp[2].low == 5.5);
  CHECK(c.inertia.comp[2].high == 6.5);
  REQUIRE(c.inertia_misalignment_deg.has_value());
  CHECK(c.inertia_misalignment_deg->kind == Distribution::Kind::normal);
  CHECK(c.inertia_misalignment_deg->sigma == 1.0);
  // An untruncated normal keeps the infinite default bounds.
  CHECK(std::isinf(c.inertia_misalignment_deg->low));
  CHECK(std::isinf(c.inertia_misalignment_deg->high));

  CHECK(c.law == basin::Law::rate_free);
  CHECK(c.n.isApprox(basin::Vec3(0.6, 0.8, 0.0)));
  CHECK(c.m.isApprox(basin::Vec3(0.0, 0.0, 1.0)));
  REQUIRE(c.K.has_value());
  CHECK_FALSE(c.K_rel.has_value());
  CHECK(c.K->kind == Distribution::Kind::lognormal);
  CHECK(c.K->median == 13.0);
  CHECK(c.K->sigma_log == 0.2);
  CHECK(c.kd.kind == Distribution::Kind::choice);
  CHECK(c.kd.values == std::vector<double>{0.5, 1.0, 2.0});  // the integer 1 is accepted
  CHECK(c.model_inertia.kind == basin::ModelInertiaSpec::Kind::given);
  CHECK(c.model_inertia.principal.is_literal());
  CHECK(c.model_inertia.principal.comp[2].value == 6.1);

  CHECK(c.attitude.kind == basin::AttitudeSpec::Kind::ball);
  CHECK(c.attitude.max_angle == Approx(30.0 * kPi / 180.0));
  for (const Distribution& d : c.omega_rel.comp) {
    CHECK(d.kind == Distribution::Kind::normal);
    CHECK(d.mean == 0.0);
    CHECK(d.sigma == 0.05);
  }

  CHECK(c.integrator.method == basin::Method::rk4);
  CHECK(c.integrator.rtol == 1e-8);
  CHECK(c.integrator.atol == 1e-11);
  CHECK(c.integrator.t_final == Approx(4 * 2 * kPi / 0.5));  // orbits = 4 at ω0 = 0.5
  CHECK(c.integrator.max_steps == 500000);
  CHECK(c.integrator.min_step == 1e-10);
  CHECK(c.integrator.max_step == 0.5);
  CHECK(c.integrator.fixed_step == 0.01);
  CHECK(c.integrator.max_wall_seconds == 30.0);

  CHECK(c.convergence.angle_tol == Approx(0.5 * kPi / 180.0));
  CHECK(c.convergence.rate_tol == 1e-3);
  CHECK(c.convergence.dwell == 5.0);
  CHECK(c.convergence.rate_bound == 100.0);
  CHECK(c.convergence.momentum_bound == 50.0);
  CHECK_FALSE(c.convergence.stop_on_certificate);
  CHECK_FALSE(c.convergence.stop_on_dwell);

  REQUIRE(c.sweep.has_value());
  CHECK(c.sweep->parameter == basin::SweepParameter::kd);
  CHECK(c.sweep->values == std::vector<double>{0.5, 1.0, 2.0});

  REQUIRE(c.requirements.p_converged_min.has_value());
  CHECK(*c.requirements.p_converged_min == 0.9);
  CHECK(c.requirements.confidence == 0.9);
  REQUIRE(c.requirements.t_settle_quantile.has_value());
  CHECK(*c.requirements.t_settle_quantile == 0.95);
  REQUIRE(c.requirements.t_settle_max.has_value());
  CHECK(*c.requirements.t_settle_max == 150.0);

  REQUIRE(c.basin_maps.size() == 2);
  CHECK(c.basin_maps[0].name == "by_angle");
  CHECK(c.basin_maps[0].x == basin::MapVariable::angle0);
  CHECK(c.basin_maps[0].x_low == 0.0);
  CHECK(c.basin_maps[0].x_high == 3.14159);
  CHECK(c.basin_maps[0].x_bins == 12);
  CHECK_FALSE(c.basin_maps[0].y.has_value());
  CHECK(c.basin_maps[1].name == "angle_rate");
  CHECK(c.basin_maps[1].x_bins == 10);  // default
  CHECK(c.basin_maps[1].y == basin::MapVariable::omega_rel0_norm);
  CHECK(c.basin_maps[1].y_high == 0.3);
  CHECK(c.basin_maps[1].y_bins == 8);
}

TEST_CASE("gyrostat.toml: wheels, K_rel, nominal model", "[config]") {
  const StudyConfig c = basin::read_study_config(data_path("valid_configs/gyrostat.toml"));
  CHECK(c.gyrostat);
  CHECK(c.law == basin::Law::gyrostat);
  CHECK(c.inertia.is_literal());
  CHECK(c.inertia.comp[2].value == 14.0);
  CHECK(c.wheel_inertia.comp[0].value == 0.2);
  CHECK(c.wheel_inertia.comp[1].value == 0.3);
  CHECK(c.wheel_inertia.comp[2].kind == Distribution::Kind::uniform);
  CHECK(c.wheel_inertia.comp[2].high == 0.5);
  CHECK(c.wheel_momentum0.is_literal());
  CHECK(c.wheel_momentum0.comp[1].value == 0.5);
  CHECK_FALSE(c.K.has_value());
  REQUIRE(c.K_rel.has_value());
  CHECK(c.K_rel->value == 2.5);
  CHECK(c.model_inertia.kind == basin::ModelInertiaSpec::Kind::nominal);
  CHECK(c.attitude.kind == basin::AttitudeSpec::Kind::uniform);
  CHECK(c.omega_rel.comp[0].value == 0.01);
  CHECK(c.omega_rel.comp[2].kind == Distribution::Kind::uniform);
  CHECK(c.integrator.method == basin::Method::rkf78);
  CHECK(c.integrator.t_final == 300.0);
  CHECK_FALSE(c.sweep.has_value());
}

TEST_CASE("sweep.toml: a range expands linearly and inclusively and the rest is default",
          "[config]") {
  const StudyConfig c = basin::read_study_config(data_path("valid_configs/sweep.toml"));
  REQUIRE(c.sweep.has_value());
  CHECK(c.sweep->parameter == basin::SweepParameter::K_rel);
  REQUIRE(c.sweep->values.size() == 5);
  const double expected[5] = {0.5, 1.0, 1.5, 2.0, 2.5};
  for (std::size_t i = 0; i < 5; ++i) CHECK(c.sweep->values[i] == Approx(expected[i]));
  CHECK(c.sweep->values.back() == 2.5);  // the end point exactly, not from + 4 * step
  // Sweeping K_rel without a gain in [control] makes K_rel the study's gain.
  CHECK_FALSE(c.K.has_value());
  REQUIRE(c.K_rel.has_value());
  CHECK(c.K_rel->value == 0.5);

  const StudyConfig d;  // the defaults of config.hpp
  CHECK(c.name == d.name);
  CHECK(c.samples == d.samples);
  CHECK(c.seed == d.seed);
  CHECK(c.omega0 == d.omega0);
  CHECK(c.gyrostat == d.gyrostat);
  CHECK(c.law == d.law);
  CHECK(c.inertia.comp[0].value == 4.0);
  CHECK(c.inertia.comp[2].value == 6.0);
  CHECK(c.kd.value == 1.0);
  CHECK(c.model_inertia.kind == basin::ModelInertiaSpec::Kind::exact);
  CHECK(c.omega_rel.comp[1].kind == Distribution::Kind::normal);
  CHECK(c.omega_rel.comp[1].sigma == 0.1);
  CHECK(c.integrator.method == d.integrator.method);
  CHECK(c.integrator.t_final == d.integrator.t_final);
  CHECK(c.integrator.rtol == d.integrator.rtol);
  CHECK(c.convergence.angle_tol == d.convergence.angle_tol);
  CHECK(c.convergence.stop_on_certificate);
  CHECK(c.basin_maps.empty());
  CHECK_FALSE(c.requirements.p_converged_min.has_value());
}

TEST_CASE("an empty study is all defaults with K = 13", "[config]") {
  const StudyConfig c = basin::parse_study_config("", "empty.toml");
  REQUIRE(c.K.has_value());
  CHECK(c.K->is_literal());
  CHECK(c.K->value == 13.0);
  CHECK_FALSE(c.K_rel.has_value());
  CHECK(c.n == basin::Vec3::UnitZ());
  CHECK(c.m == basin::Vec3::UnitY());
  CHECK_FALSE(c.sweep.has_value());
  CHECK(c.source_path == "empty.toml");
}

TEST_CASE("small rules: inference, integers as floats, shared distributions", "[config]") {
  SECTION("model = gyrostat alone implies the gyrostat law, and vice versa") {
    CHECK(basin::parse_study_config("[plant]\nmodel = \"gyrostat\"\n", "a.toml").law ==
          basin::Law::gyrostat);
    CHECK(basin::parse_study_config("[control]\nlaw = \"gyrostat\"\n", "a.toml").gyrostat);
  }
  SECTION("integers where floats are expected") {
    const StudyConfig c = basin::parse_study_config(
        "[orbit]\nomega0 = 2\n[integrator]\nt_final = 100\n[control]\nn = [0, 0, 1]\n", "a.toml");
    CHECK(c.omega0 == 2.0);
    CHECK(c.integrator.t_final == 100.0);
  }
  SECTION("one distribution table is drawn per component") {
    const StudyConfig c = basin::parse_study_config(
        "[plant]\ninertia = { dist = \"uniform\", low = 4.0, high = 6.0 }\n", "a.toml");
    for (const Distribution& d : c.inertia.comp) {
      CHECK(d.kind == Distribution::Kind::uniform);
      CHECK(d.low == 4.0);
      CHECK(d.high == 6.0);
    }
  }
  SECTION("early_stop = true sets both stopping rules") {
    const StudyConfig c = basin::parse_study_config("[convergence]\nearly_stop = true\n", "a.toml");
    CHECK(c.convergence.stop_on_certificate);
    CHECK(c.convergence.stop_on_dwell);
  }
  SECTION("a flat body (A + B = C) is physical") {
    CHECK_NOTHROW(basin::parse_study_config("[plant]\ninertia = [1.0, 2.0, 3.0]\n", "a.toml"));
  }
  SECTION("a unit vector typed to 1e-12 is accepted") {
    CHECK_NOTHROW(basin::parse_study_config(
        "[control]\nn = [0.0, 0.0, 1.000000000001]\nm = [0.0, 1.0, 0.0]\n", "a.toml"));
  }
  SECTION("a kd distribution truncated at 0 is accepted") {
    const StudyConfig c = basin::parse_study_config(
        "[control]\nkd = { dist = \"normal\", mean = 1.0, sigma = 0.5, low = 0.0 }\n", "a.toml");
    CHECK(c.kd.low == 0.0);
    CHECK(std::isinf(c.kd.high));
  }
  SECTION("a range sweep may run downwards") {
    const StudyConfig c = basin::parse_study_config(
        "[sweep]\nparameter = \"orbit.omega0\"\nrange = { from = 2.0, to = 0.0, count = 3 }\n",
        "a.toml");
    CHECK(c.sweep->values == std::vector<double>{2.0, 1.0, 0.0});
  }
}

TEST_CASE("messages name file, line, column and key, and suggest a fix", "[config]") {
  const std::string msg = error_of("[plant]\ninertai = [4.0, 5.0, 6.0]\n", "s.toml");
  CHECK(msg.rfind("s.toml:2:1: key `plant.inertai`: unknown key", 0) == 0);
  CHECK(msg.find("did you mean `inertia`?") != std::string::npos);

  // A key under the wrong header is pointed to its section.
  CHECK(error_of("[convergence]\nrtol = 1e-9\n").find("it belongs in [integrator]") !=
        std::string::npos);
  CHECK(error_of("samples = 10\n").find("it belongs in [study]") != std::string::npos);
  CHECK(error_of("[requirements]\nconfidence = 2\n").find("must be in (0, 1)") !=
        std::string::npos);

  const std::string col = error_of("[control]\nkd =    -1.0\n", "s.toml");
  CHECK(col.rfind("s.toml:2:9: key `control.kd`: must be >= 0, got -1", 0) == 0);

  // The second of two conflicting keys is the one reported, wherever it is.
  const std::string both = error_of("[control]\nK_rel = 2.0\nkd = 1.0\nK = 13.0\n", "s.toml");
  CHECK(both.rfind("s.toml:4:5: key `control.K`:", 0) == 0);

  const std::string norm = error_of("[control]\nn = [0.0, 3.0, 4.0]\nm = [1.0, 0.0, 0.0]\n");
  CHECK(norm.find("n = [0, 0.59999999999999998, 0.80000000000000004]") != std::string::npos);
}

TEST_CASE("an unreadable file is a ConfigError naming it", "[config]") {
  const std::string path = data_path("valid_configs/does_not_exist.toml");
  try {
    basin::read_study_config(path);
    FAIL("read_study_config did not throw");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).find(path) != std::string::npos);
  }
}

TEST_CASE("describe_study summarises what would run", "[config]") {
  const StudyConfig c = basin::read_study_config(data_path("valid_configs/full.toml"));
  const std::string text = basin::describe_study(c);
  CHECK(text.find("full-study_1.v2") != std::string::npos);
  CHECK(text.find("rate_free") != std::string::npos);
  CHECK(text.find("control.kd over 3 values: 0.5, 1, 2") != std::string::npos);
  CHECK(text.find("kd = swept (see below)") != std::string::npos);
  CHECK(text.find("7500 run(s) = 3 sweep row(s) x 2500 samples") != std::string::npos);
  CHECK(text.find("within 30 deg") != std::string::npos);
  CHECK(text.find("angle_rate") != std::string::npos);
}

// Each file's first line is `# expect: FRAGMENT`, its second `# line: N`, the line that the
// error must point at. The message must contain the fragment and start with "PATH:N:COL: ".
TEST_CASE("every config in tests/data/invalid_configs is rejected at the right line", "[config]") {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(data_path("invalid_configs"))) {
    if (entry.path().extension() == ".toml") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() >= 30);

  for (const fs::path& file : files) {
    INFO("file: " << file.filename().string());
    std::ifstream in(file);
    std::string expect_line, line_line;
    std::getline(in, expect_line);
    std::getline(in, line_line);
    const std::string expect_tag = "# expect: ", line_tag = "# line: ";
    REQUIRE(expect_line.rfind(expect_tag, 0) == 0);
    REQUIRE(line_line.rfind(line_tag, 0) == 0);
    const std::string fragment = expect_line.substr(expect_tag.size());
    const int line = std::stoi(line_line.substr(line_tag.size()));
    REQUIRE_FALSE(fragment.empty());

    std::string message;
    try {
      basin::read_study_config(file.string());
    } catch (const ConfigError& e) {
      message = e.what();
    }
    INFO("message: " << message);
    REQUIRE_FALSE(message.empty());  // it must throw ConfigError
    CHECK(message.find(fragment) != std::string::npos);
    const std::regex head(
        "^" + std::regex_replace(file.string(), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
        ":" + std::to_string(line) + ":[1-9][0-9]*: ");
    CHECK(std::regex_search(message, head));
  }
}

TEST_CASE("the example config of docs/MODEL.md#study-config is valid as written", "[config]") {
  // tests/data/valid_configs/spec_example.toml is the example of docs/MODEL.md#study-config,
  // verbatim. It sets K = 13 and sweeps control.K_rel: the swept gain replaces the study's own.
  const StudyConfig cfg =
      basin::read_study_config(std::string(BASIN_TEST_DATA) + "/valid_configs/spec_example.toml");
  REQUIRE(cfg.sweep);
  CHECK(cfg.sweep->parameter == basin::SweepParameter::K_rel);
  CHECK(cfg.sweep->values == std::vector<double>{0.5, 1.0, 1.5, 2.0, 2.5});
  CHECK_FALSE(cfg.K);
  REQUIRE(cfg.K_rel);
  CHECK(cfg.K_rel->value == 0.5);
  CHECK(cfg.samples == 10000);
  CHECK(cfg.integrator.method == basin::Method::dopri5);
  CHECK(cfg.convergence.angle_tol == Approx(0.1 * basin::kPi / 180.0));
}

TEST_CASE("a study file must state its target and hold settings, a stored config need not",
          "[config]") {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("basin_cfg_rules_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string p = (dir / name).string();
    std::ofstream(p) << text;
    return p;
  };
  auto error_of = [](const std::string& path) -> std::string {
    try {
      (void)basin::read_study_config(path);
    } catch (const basin::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  CHECK_THAT(error_of(dir.string()), Catch::Contains("is a directory"));
  CHECK_THAT(error_of(write("empty.toml", "")), Catch::Contains(":1:1: the study config holds no"));
  CHECK_THAT(error_of(write("comments.toml", "# a comment\n\n# another\n")),
             Catch::Contains("holds no settings"));
  CHECK_THAT(error_of(write("no_m.toml", "[control]\nn = [0.0, 0.0, 1.0]\n")),
             Catch::Contains("no_m.toml:1:1: key `control.m`: is required"));
  CHECK_THAT(error_of(write("no_target.toml", "[plant]\ninertia = [4.0, 5.0, 6.0]\n")),
             Catch::Contains("key `control.n`: is required"));
  CHECK(
      error_of(write("ok.toml", "[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n")).empty());
  // The config text stored in an older results file may lack the target: it still reads.
  CHECK_NOTHROW(basin::parse_study_config("[plant]\ninertia = [4.0, 5.0, 6.0]\n", "stored"));
  // A real orbit's omega0 with the time-scale defaults is refused in a file, naming the keys.
  const std::string si = write("si.toml",
                               "[orbit]\nomega0 = 0.00113\n[control]\nn = [0.0, 0.0, 1.0]\n"
                               "m = [0.0, 1.0, 0.0]\n[convergence]\nrate_tol = 1e-7\n");
  const std::string e = error_of(si);
  CHECK_THAT(e, Catch::Contains("si.toml:2:10: key `orbit.omega0`") &&
                    Catch::Contains("convergence.dwell") && Catch::Contains("control.kd") &&
                    !Catch::Contains("convergence.rate_tol,"));
  CHECK_NOTHROW(basin::parse_study_config(
      "[orbit]\nomega0 = 0.00113\n[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n",
      "stored"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("bounded input: 16 MiB of text at most, and short messages for huge keys", "[config]") {
  const std::string target = "[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n";
  std::string big = target;
  big.resize(basin::kMaxConfigBytes + 1, '#');
  CHECK_THROWS_WITH(basin::parse_study_config(big, "big.toml"),
                    Catch::Contains("larger than 16 MiB"));
  std::string at_limit = target + "#";
  at_limit.resize(basin::kMaxConfigBytes, '#');
  CHECK_NOTHROW(basin::parse_study_config(at_limit, "limit.toml"));
  const std::string key(1 << 20, 'k');
  try {
    (void)basin::parse_study_config(target + "[study]\n" + key + " = 1\n", "key.toml");
    FAIL("a key of a megabyte was accepted");
  } catch (const ConfigError& e) {
    const std::string m = e.what();
    CHECK(m.size() < 1000);
    CHECK(m.find("… (1048582 bytes)") != std::string::npos);  // study. and the key
  }
}

TEST_CASE("the user rules: parse_user_study_config refuses what read_study_config refuses",
          "[config]") {
  CHECK_NOTHROW(basin::parse_study_config("", "<string>"));  // a stored config: old defaults
  CHECK_THROWS_WITH(basin::parse_user_study_config("", "<string>"),
                    Catch::Contains("holds no settings"));
  CHECK_THROWS_WITH(basin::parse_user_study_config("# only\n# comments\n", "<string>"),
                    Catch::Contains("holds no settings"));
  CHECK_THROWS_WITH(basin::parse_user_study_config("[plant]\ninertia = [4.0, 5.0, 6.0]\n", "x"),
                    Catch::Contains("key `control.n`: is required"));
}
