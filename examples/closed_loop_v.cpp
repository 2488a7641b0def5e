// One closed-loop run of law (1.4) of the seed (the full-state law) with a step observer: the
// Lyapunov function V of the closed loop (docs/MODEL.md) is printed along the run and must not
// increase, since V' <= 0 for this law with an exact model and no perturbation. A user of the
// installed library writes this much to run one case of a study in their own program.
//
// Output: one line "t V" per printed step, then "V0 = ..., V_end = ..., outcome = ...".
#include <cstdio>
#include <string>

#include "dynamics/closed_loop.hpp"
#include "io/config_reader.hpp"
#include "study/sample.hpp"

int main() {
  // A study as a user would write it; every key not given takes its default (README.md).
  const basin::StudyConfig cfg = basin::parse_study_config(R"(
[study]
name = "example"
seed = 42
[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
kd = 1.0
)",
                                                           "example.toml");
  // Sample 0 of the study: its plant, gains and initial state, drawn from (seed, index) alone.
  const basin::RunInput in = basin::draw_sample(cfg, 0);
  const basin::ClosedLoop loop(in.plant, in.control, in.perturbations);

  int step = 0;
  const basin::StepObserver print_v = [&](const basin::ObservedStep& s) {
    if (step++ % 25 == 0) std::printf("%.6f %.12e\n", s.t, loop.lyapunov(s.x));
  };
  const basin::RunRecord r = basin::run_sample(cfg, 0, 0, print_v);
  std::printf("V0 = %.12e, V_end = %.12e, outcome = %s, steps = %lld\n", r.out.V0, r.out.V_final,
              basin::outcome_name(r.out.outcome), static_cast<long long>(r.out.n_steps));
  return r.out.outcome == basin::Outcome::converged ? 0 : 1;
}
