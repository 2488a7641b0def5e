// The resolved config (io/config_writer.hpp): parsing the written text gives the same config.
// For every study in the repository: the text is a fixed point (written, parsed and written
// again it is the same text), every config field (io/config_fields.hpp) has the same value,
// and the first samples of the first and last sweep rows run to bit-identical records.
#include <catch2/catch.hpp>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "io/config_fields.hpp"
#include "io/config_reader.hpp"
#include "io/config_writer.hpp"
#include "study/sample.hpp"

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> study_files(const std::string& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(fs::path(BASIN_SOURCE_DIR) / dir))
    if (e.path().extension() == ".toml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// Every byte of two records but the wall time (not reproducible) and the padding.
bool same_record(basin::RunRecord a, basin::RunRecord b) {
  a.wall_seconds = b.wall_seconds = 0.0;
  return std::memcmp(&a.out, &b.out, sizeof a.out) == 0 && a.index == b.index &&
         std::memcmp(a.alpha0, b.alpha0, sizeof a.alpha0) == 0 &&
         std::memcmp(a.omega_rel0, b.omega_rel0, sizeof a.omega_rel0) == 0 &&
         std::memcmp(a.inertia, b.inertia, sizeof a.inertia) == 0 &&
         std::memcmp(a.perturbation, b.perturbation, sizeof a.perturbation) == 0 && a.K == b.K;
}

void check_round_trip(const fs::path& p, bool run) {
  INFO("study " << p.string());
  const basin::StudyConfig cfg = basin::read_study_config(p.string());
  const std::string text = basin::resolved_config_toml(cfg);
  INFO("resolved config:\n" << text);
  basin::StudyConfig again;
  REQUIRE_NOTHROW(again = basin::parse_study_config(text, p.string() + ":config_resolved"));
  CHECK(basin::resolved_config_toml(again) == text);
  for (const basin::ConfigField& f : basin::config_fields()) {
    INFO("field " << f.key);
    CHECK(f.text(again) == f.text(cfg));
  }
  if (!run) return;
  const std::size_t rows = basin::sweep_count(cfg);
  for (const std::size_t s : {std::size_t{0}, rows - 1}) {
    const basin::StudyConfig a = basin::config_for_sweep(cfg, s);
    const basin::StudyConfig b = basin::config_for_sweep(again, s);
    for (std::uint64_t i = 0; i < 2; ++i) {
      INFO("sweep row " << s << " sample " << i);
      CHECK(same_record(basin::run_sample(a, s, i), basin::run_sample(b, s, i)));
    }
  }
}

}  // namespace

TEST_CASE("resolved config: the reference studies round-trip to bit-identical runs", "[config]") {
  const auto files = study_files("data/reference");
  REQUIRE(files.size() >= 6);
  for (const fs::path& p : files) check_round_trip(p, true);
}

TEST_CASE("resolved config: every shipped and test study round-trips", "[config]") {
  std::vector<fs::path> files = study_files("studies");
  for (const fs::path& p : study_files("tests/data/valid_configs")) files.push_back(p);
  REQUIRE(files.size() >= 20);
  for (const fs::path& p : files) check_round_trip(p, false);
}

TEST_CASE("resolved config: defaults are written out", "[config]") {
  const basin::StudyConfig cfg = basin::parse_study_config("[study]\nname = \"d\"\n", "min.toml");
  const std::string text = basin::resolved_config_toml(cfg);
  for (const char* key : {"samples = 1000", "seed = 1", "law = \"full_state\"", "K = 13",
                          "rtol = 1e-09", "max_step = inf", "angle_tol_deg = 0.1",
                          "early_stop = true", "omega_rel = [{ dist = \"normal\""}) {
    INFO(key << " in\n" << text);
    CHECK(text.find(key) != std::string::npos);
  }
}
