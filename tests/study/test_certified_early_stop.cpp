// Certified early stopping (docs/MODEL.md#certified-convergence) proved on data: over 2000 samples
// per law, stopping a run as soon as its outcome is certain (the Lyapunov certificate, or the dwell
// rule) gives the same outcome and a bit-identical settling time as integrating every run to the
// horizon.
#include <oneapi/tbb/parallel_for.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "io/config_reader.hpp"
#include "run/run.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

std::string study_text(const std::string& plant_and_law) {
  return R"(
[study]
name = "early_stop_proof"
samples = 2000
seed = 4242
[orbit]
omega0 = 1.0
)" + plant_and_law +
         R"(
[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.2 }
[integrator]
method = "rkf78"
rtol = 1e-9
atol = 1e-12
t_final = 300.0
)";
}

struct Pair {
  RunResult early, full;
};

std::vector<Pair> run_both(const StudyConfig& cfg) {
  std::vector<Pair> out(cfg.samples);
  oneapi::tbb::parallel_for(std::uint64_t{0}, cfg.samples, [&](std::uint64_t i) {
    RunInput in = draw_sample(cfg, i);
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = true;
    out[i].early = integrate_run(in);
    in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
    out[i].full = integrate_run(in);
  });
  return out;
}

bool bit_equal(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0;
}

void check_agreement(const std::string& name, const std::vector<Pair>& pairs) {
  std::size_t certified = 0, outcome_mismatch = 0, settle_mismatch = 0;
  double rhs_early = 0, rhs_full = 0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Pair& p = pairs[i];
    if (p.early.outcome != p.full.outcome) {
      ++outcome_mismatch;
      UNSCOPED_INFO(name << " sample " << i << ": early " << outcome_name(p.early.outcome)
                         << " vs full " << outcome_name(p.full.outcome));
    }
    if (!bit_equal(p.early.t_settle, p.full.t_settle)) {
      ++settle_mismatch;
      UNSCOPED_INFO(name << " sample " << i << ": t_settle " << p.early.t_settle << " vs "
                         << p.full.t_settle);
    }
    certified += p.early.certified ? 1 : 0;
    rhs_early += static_cast<double>(p.early.n_rhs);
    rhs_full += static_cast<double>(p.full.n_rhs);
  }
  WARN(name << ": " << certified << " of " << pairs.size() << " certified; RHS evaluations "
            << rhs_full / rhs_early << "x fewer with early stopping");
  CHECK(outcome_mismatch == 0);
  CHECK(settle_mismatch == 0);
  // The certificate must actually be doing the work for these exact-model laws.
  CHECK(certified > pairs.size() / 2);
}

}  // namespace

TEST_CASE("early stopping agrees with runs to the horizon: full_state (1.4)", "[early_stop]") {
  const StudyConfig cfg = parse_study_config(study_text(R"(
[plant]
model = "rigid"
inertia = { dist = "uniform", low = 3.0, high = 7.0 }
[control]
law = "full_state"
K_rel = 2.2
kd = 1.0
)"),
                                             "full_state.toml");
  check_agreement("full_state", run_both(cfg));
}

TEST_CASE("early stopping agrees with runs to the horizon: gyrostat (2.5)", "[early_stop]") {
  const StudyConfig cfg = parse_study_config(study_text(R"(
[plant]
model = "gyrostat"
inertia = [4.0, 5.0, 6.0]
wheel_inertia = [0.1, 0.1, 0.1]
wheel_momentum0 = { dist = "normal", mean = 0.0, sigma = 0.5 }
[control]
law = "gyrostat"
K = 13.0
kd = 1.0
)"),
                                             "gyrostat.toml");
  check_agreement("gyrostat", run_both(cfg));
}
