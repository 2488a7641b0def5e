// Runs in SIMD lanes (run/lanes.hpp): a run's record is the same bit for bit whatever lane,
// batch and width it was integrated in, and the same as integrate_run gives for it alone (the
// scalar path of basin replay). Studies of each law with lane kernels, each pair, principal and
// misaligned (non-principal) inertia, exact and nominal models, early stop on and off.
#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <cstring>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "run/lanes.hpp"
#include "run/run.hpp"
#include "study/sample.hpp"

namespace {

using namespace basin;

std::string study(const std::string& law, const std::string& method, bool misaligned,
                  const std::string& model, bool early_stop) {
  return R"(
[study]
name = "lanes"
samples = 120
seed = 2718

[plant]
model = "rigid"
inertia = [{ dist = "uniform", low = 3.0, high = 5.0 }, 5.0, { dist = "uniform", low = 5.5, high = 7.0 }]
)" +
         std::string(
             misaligned
                 ? "inertia_misalignment_deg = { dist = \"normal\", mean = 0.0, sigma = 5.0 }\n"
                 : "") +
         R"(
[control]
law = ")" +
         law + R"("
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = { dist = "uniform", low = 0.8, high = 3.0 }
kd = { dist = "lognormal", median = 1.0, sigma_log = 0.3 }
model_inertia = )" +
         model + R"(

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.2 }

[integrator]
method = ")" +
         method + R"("
rtol = 1e-8
atol = 1e-11
t_final = 80.0

[convergence]
angle_tol_deg = 0.5
rate_tol = 1e-3
dwell = 5.0
early_stop = )" +
         (early_stop ? "true" : "false") + "\n";
}

bool same_bits(const RunResult& a, const RunResult& b) {
  return std::memcmp(static_cast<const RunOutputs*>(&a), static_cast<const RunOutputs*>(&b),
                     sizeof(RunOutputs)) == 0 &&
         std::memcmp(a.x_final.data(), b.x_final.data(), sizeof(State)) == 0 &&
         a.interrupted == b.interrupted;
}

}  // namespace

TEST_CASE("lanes: every width, batch and order gives integrate_run's bits", "[run][lanes]") {
  struct Case {
    const char* law;
    const char* method;
    bool misaligned;
    const char* model;
    bool early_stop;
  };
  const Case cases[] = {
      {"full_state", "auto", false, "\"exact\"", true},
      {"full_state", "dopri5", true, "\"nominal\"", true},
      {"full_state", "dop853", true, "\"exact\"", false},
      {"rate_free", "auto", true, "\"exact\"", true},
      {"rate_free", "dopri5", false, "\"nominal\"", true},
  };
  std::mt19937_64 shuffle_rng(7);
  for (const Case& c : cases) {
    INFO(c.law << " " << c.method << (c.misaligned ? " misaligned" : " principal") << " model "
               << c.model << (c.early_stop ? " early stop" : " full horizon"));
    const StudyConfig cfg = parse_study_config(
        study(c.law, c.method, c.misaligned, c.model, c.early_stop), "lanes.toml");
    std::vector<RunInput> in;
    for (std::uint64_t i = 0; i < cfg.samples; ++i) in.push_back(draw_sample(cfg, i));
    for (const RunInput& r : in) REQUIRE(runs_in_lanes(r));

    std::vector<RunResult> alone;
    for (const RunInput& r : in) alone.push_back(integrate_run(r));
    std::vector<int> outcomes(kOutcomeCount, 0);
    for (const RunResult& r : alone) ++outcomes[static_cast<std::size_t>(r.outcome)];
    for (int k = 0; k < kOutcomeCount; ++k)
      UNSCOPED_INFO(outcome_name(k) << ": " << outcomes[static_cast<std::size_t>(k)]);

    // kBaselineLane: the arithmetic of a CPU without FMA (libm's fma), on any CPU.
    for (const int width : {kBaselineLane, 1, 2, 4, 8}) {
      INFO("width " << width << " (this CPU's widest: " << lane_width() << ")");
      std::vector<RunResult> batch(in.size());
      integrate_runs(in, batch, width);
      int same = 0;
      for (std::size_t i = 0; i < in.size(); ++i) same += same_bits(batch[i], alone[i]) ? 1 : 0;
      CHECK(same == static_cast<int>(in.size()));
    }
    // Another batch composition: the runs shuffled and cut into uneven pieces.
    std::vector<std::size_t> order(in.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), shuffle_rng);
    int same = 0;
    for (std::size_t b = 0; b < order.size();) {
      const std::size_t e = std::min(order.size(), b + 1 + (b * 7) % 23);
      std::vector<RunInput> piece;
      for (std::size_t j = b; j < e; ++j) piece.push_back(in[order[j]]);
      std::vector<RunResult> out(piece.size());
      integrate_runs(piece, out);
      for (std::size_t j = b; j < e; ++j) same += same_bits(out[j - b], alone[order[j]]) ? 1 : 0;
      b = e;
    }
    CHECK(same == static_cast<int>(in.size()));
  }
}

TEST_CASE("lanes: which runs take them", "[run][lanes]") {
  const StudyConfig cfg =
      parse_study_config(study("full_state", "auto", false, "\"exact\"", true), "lanes.toml");
  RunInput in = draw_sample(cfg, 0);
  CHECK(runs_in_lanes(in));
  in.integrator.method = Method::rkf78;  // an odeint method
  CHECK_FALSE(runs_in_lanes(in));
  in.integrator.method = Method::dopri5;
  CHECK(runs_in_lanes(in));
  in.integrator.rtol = in.integrator.atol = 1e-2;  // auto would choose dopri5 here too
  in.integrator.method = Method::auto_;
  CHECK(runs_in_lanes(in));
  in.x0[9] = 0.1;  // wheel momentum: not the rigid loop
  CHECK_FALSE(runs_in_lanes(in));
  in.x0[9] = 0.0;
  in.plant.eccentricity = 0.1;  // an eccentric orbit
  CHECK_FALSE(runs_in_lanes(in));
  in.plant.eccentricity = 0.0;
  in.control.law = Law::quaternion_pd;  // no lane kernel
  CHECK_FALSE(runs_in_lanes(in));
}

TEST_CASE("lanes: a stop flag set before a run's turn leaves it interrupted", "[run][lanes]") {
  const StudyConfig cfg =
      parse_study_config(study("full_state", "auto", false, "\"exact\"", true), "lanes.toml");
  std::atomic<bool> stop{true};
  std::vector<RunInput> in;
  for (std::uint64_t i = 0; i < 20; ++i) {
    in.push_back(draw_sample(cfg, i));
    in.back().stop = &stop;
  }
  std::vector<RunResult> out(in.size());
  integrate_runs(in, out);
  for (const RunResult& r : out) CHECK(r.interrupted);
}

TEST_CASE("lanes: the quiet steps stop for the guarded loop's checks where the driver does",
          "[run][lanes]") {
  // The step budget ends some runs mid-way (integrator_failure at the attempt the budget runs
  // out), and a stop flag (never set) and a finite wall-clock limit (never reached) make the
  // quiet steps hand every 64th and 256th attempt to the driver: the records must be those of
  // the baseline lane, which takes every attempt through the driver.
  std::string text = study("full_state", "dopri5", false, "\"exact\"", true);
  text.replace(text.find("t_final = 80.0"), 14,
               "t_final = 80.0\nmax_steps = 1500\nmax_wall_seconds = 1e6");
  const StudyConfig cfg = parse_study_config(text, "lanes.toml");
  const std::atomic<bool> stop{false};
  std::vector<RunInput> in;
  for (std::uint64_t i = 0; i < 64; ++i) {
    in.push_back(draw_sample(cfg, i));
    in.back().stop = &stop;
  }
  std::vector<RunResult> reference(in.size()), lanes(in.size());
  integrate_runs(in, reference, kBaselineLane);
  integrate_runs(in, lanes);
  int budget = 0, same = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    budget += reference[i].outcome == Outcome::integrator_failure ? 1 : 0;
    same += same_bits(lanes[i], reference[i]) ? 1 : 0;
  }
  INFO(budget << " of " << in.size() << " runs ran out of steps");
  CHECK(budget > 0);
  CHECK(budget < static_cast<int>(in.size()));
  CHECK(same == static_cast<int>(in.size()));
}
