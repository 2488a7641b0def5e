// Runs in SIMD lanes (run/lanes.hpp): a run's record is the same bit for bit whatever lane,
// batch and width it was integrated in, and the same as integrate_run gives for it alone (the
// scalar path of basin replay), and as the baseline lane, which takes every attempt through the
// driver (no quiet steps, libm's fma). Studies of every loop kind: each law, each pair, principal
// and misaligned (non-principal) inertia, exact and nominal models, early stop on and off, the
// actuator limits, external torques (constant and periodic), sampled-data control (hold, delay,
// sensor noise and bias), a gyrostat with its wheel limits, an eccentric orbit, and both outcome
// rules.
#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <cstring>
#include <memory>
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

// Every run of `cfg` in lanes at every width, from the baseline lane, and in shuffled uneven
// batches gives integrate_run's bits; returns the runs alone.
std::vector<RunResult> check_same_bits(const StudyConfig& cfg, std::mt19937_64& shuffle_rng) {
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
  return alone;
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
    check_same_bits(parse_study_config(study(c.law, c.method, c.misaligned, c.model, c.early_stop),
                                       "lanes.toml"),
                    shuffle_rng);
  }
}

// A study of the loop kinds beyond the seed's ideal loop: `sections` holds [plant], [control]
// and the perturbations' tables, `conv` the [convergence] keys.
std::string kind_study(const std::string& name, int samples, const std::string& sections,
                       const std::string& method, double t_final, const std::string& conv) {
  return "[study]\nname = \"" + name + "\"\nsamples = " + std::to_string(samples) +
         "\nseed = 4242\n\n" + sections + R"(
[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.2 }

[integrator]
method = ")" +
         method + "\"\nrtol = 1e-8\natol = 1e-11\nt_final = " + std::to_string(t_final) +
         "\n\n[convergence]\nangle_tol_deg = 0.5\nrate_tol = 1e-3\ndwell = 5.0\n" + conv;
}

const char* const kRigid = R"([plant]
model = "rigid"
inertia = [{ dist = "uniform", low = 3.5, high = 4.5 }, 5.0, { dist = "uniform", low = 5.5, high = 6.5 }]
)";
const char* const kMisaligned =
    "inertia_misalignment_deg = { dist = \"normal\", mean = 0.0, sigma = 3.0 }\n";
const char* const kSeedLaw = R"(
[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = { dist = "uniform", low = 1.0, high = 2.5 }
kd = { dist = "lognormal", median = 2.0, sigma_log = 0.3 }
model_inertia = "nominal"
)";

TEST_CASE("lanes: every loop kind gives integrate_run's bits at every width", "[run][lanes]") {
  struct Case {
    const char* what;
    std::string toml;
    // What the case must exercise, checked on its runs: some run at a limit (a momentum limit
    // counts too), some at a momentum limit, the window rule.
    bool saturates, momentum_limited, window_rule;
  };
  const std::string rigid = kRigid, misaligned = std::string(kRigid) + kMisaligned;
  const std::string seed_law = kSeedLaw;
  const std::string rate_free =
      std::string(kSeedLaw).replace(seed_law.find("full_state"), 10, "rate_free");
  const std::string pd = R"(
[control]
law = "quaternion_pd"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
kp = { dist = "uniform", low = 5.0, high = 15.0 }
kd = { dist = "uniform", low = 3.0, high = 6.0 }
model_inertia = "nominal"
)";
  const std::string gyrostat = R"([plant]
model = "gyrostat"
inertia = [4.0, 5.0, { dist = "uniform", low = 5.8, high = 6.2 }]
wheel_inertia = { dist = "uniform", low = 0.05, high = 0.15 }
wheel_momentum0 = { dist = "normal", mean = 0.0, sigma = 0.5 }

[control]
law = "gyrostat"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = 2.2
kd = 3.0
)";
  const std::string saturation = R"(
[actuator]
torque_max = { dist = "uniform", low = 1.0, high = 4.0 }
torque_max_norm = { dist = "uniform", low = 2.0, high = 6.0 }
)";
  const std::string disturbance = R"(
[disturbance]
torque_body = { dist = "normal", mean = 0.0, sigma = 0.02 }
torque_orbital = { dist = "normal", mean = 0.0, sigma = 0.02 }
)";
  const std::string periodic = R"(
[disturbance]
torque_body = { dist = "normal", mean = 0.0, sigma = 0.01 }
torque_periodic = { amplitude = [0.02, 0.05, 0.03], phase_deg = [0.0, { dist = "uniform", low = 0.0, high = 360.0 }, 90.0] }
)";
  const std::string hold =
      "period = 0.05\ndelay = { dist = \"uniform\", low = 0.0, high = 0.02 }\n";
  const std::string bias = R"(
[sensor]
rate_bias = { dist = "normal", mean = 0.0, sigma = 2e-4 }
)";
  const std::string noise = R"(
[sensor]
attitude_noise_deg = 0.01
rate_noise = 1e-4
rate_bias = { dist = "normal", mean = 0.0, sigma = 1e-4 }
)";
  const std::string wheels = R"(
[actuator]
wheel_momentum_max = { dist = "uniform", low = 1.5, high = 4.0 }
wheel_torque_max = 4.0
)";
  const std::string no_early = "early_stop = false\n";
  const std::string window = "window = 10.0\n";
  const std::string eccentric = "[orbit]\neccentricity = 0.05\n\n";
  const Case cases[] = {
      {"saturated and disturbed, misaligned, auto",
       kind_study("sat", 200, misaligned + seed_law + saturation + disturbance, "auto", 60.0, ""),
       true, false, false},
      {"saturated, dopri5, no early stop",
       kind_study("sat5", 160, rigid + seed_law + saturation, "dopri5", 40.0, no_early), true,
       false, false},
      {"periodic torque (window rule), principal, dopri5",
       kind_study("per", 48, rigid + seed_law + periodic, "dopri5", 30.0, no_early + window), false,
       false, true},
      {"sampled, hold and delay, bias, per-axis limit, auto",
       kind_study("zoh", 200, rigid + seed_law + hold + "\n[actuator]\ntorque_max = 3.0\n" + bias,
                  "auto", 40.0, ""),
       true, false, false},
      {"sampled with sensor noise (window rule), misaligned, dopri5",
       kind_study("noise", 160, misaligned + seed_law + hold + noise, "dopri5", 40.0, window),
       false, false, true},
      {"rate-free law sampled with a delay, no noise (the kernel's samples), dopri5",
       kind_study("rf_zoh", 160, misaligned + rate_free + hold, "dopri5", 40.0, ""), false, false,
       false},
      {"quaternion PD sampled with a delay and a disturbance, no noise, auto",
       kind_study("pd_zoh", 160, rigid + pd + hold + disturbance, "auto", 40.0, ""), false, false,
       false},
      {"rate-free law sampled, attitude noise, auto",
       kind_study(
           "rf", 120,
           rigid + rate_free + "period = 0.05\n" + "\n[sensor]\nattitude_noise_deg = 0.005\n",
           "auto", 40.0, window),
       false, false, true},
      {"gyrostat with wheel limits, dopri5",
       kind_study("gyro", 200, gyrostat + wheels, "dopri5", 60.0, ""), true, true, false},
      {"gyrostat sampled with wheel limits and a disturbance, auto",
       kind_study("gyro_zoh", 160, gyrostat + hold + wheels + disturbance, "auto", 40.0, ""), true,
       true, false},
      {"eccentric orbit (window rule, forced), auto",
       kind_study("ecc", 48, eccentric + rigid + seed_law, "auto", 30.0, no_early + window), false,
       false, true},
      {"eccentric gyrostat with its wheels, dopri5",
       kind_study("ecc_gyro", 48, eccentric + gyrostat, "dopri5", 30.0, no_early + window), false,
       false, true},
      {"quaternion PD, continuous, misaligned, dopri5",
       kind_study("pd", 200, misaligned + pd, "dopri5", 40.0, ""), false, false, false},
      {"quaternion PD sampled with noise, saturation and a disturbance, auto",
       kind_study("pd_hw", 160, rigid + pd + hold + saturation + disturbance + noise, "auto", 40.0,
                  window),
       true, false, true},
  };
  std::mt19937_64 shuffle_rng(11);
  for (const Case& c : cases) {
    INFO(c.what);
    const StudyConfig cfg = parse_study_config(c.toml, "lanes.toml");
    const std::vector<RunResult> alone = check_same_bits(cfg, shuffle_rng);
    const RunInput first = draw_sample(cfg, 0);
    CHECK(uses_window_rule(first) == c.window_rule);
    int saturated = 0, momentum_limited = 0;
    for (const RunResult& r : alone) {
      saturated += r.saturated_fraction > 0.0 ? 1 : 0;
      momentum_limited += r.momentum_limit_time > 0.0 ? 1 : 0;
    }
    INFO(saturated << " runs saturated, " << momentum_limited << " at a momentum limit");
    CHECK((saturated > 0) == c.saturates);
    CHECK((momentum_limited > 0) == c.momentum_limited);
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
  in.plant.eccentricity = 0.1;  // an eccentric orbit: its own kernels
  CHECK(runs_in_lanes(in));
  in.plant.eccentricity = 0.0;
  in.control.law = Law::quaternion_pd;
  CHECK(runs_in_lanes(in));
  in.control.law = Law::gyrostat;  // the gyrostat law needs a plant with wheels
  CHECK_FALSE(runs_in_lanes(in));
  in.control.law = Law::full_state;
  // A perturbation that does not describe itself for the lanes keeps its runs on the scalar
  // loop.
  struct Opaque final : Perturbation {
    const char* name() const override { return "opaque"; }
  };
  in.perturbations.items.push_back(std::make_shared<Opaque>());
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
