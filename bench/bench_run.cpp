// basin_bench: the cost of one run in the reference case of docs/MODEL.md#reference-case
// (Θ = diag(4,5,6), ω0 = 1, kd = 1, K = 13, n = e3, m = e2, law full_state), from uniformly
// random attitudes with ω1 ~ N(0, σ²) per component (σ = 0.1 rad/s by default, the default of
// initial.omega_rel; --omega-sigma 0 starts at rest), τ = 200, rtol 1e-10, atol 1e-12.
//
// It times integrate_run for dopri5 and rkf78, each (a) to the full horizon with early
// stopping off and (b) with both early-stop rules on, against the baseline of the speed goal: a
// straightforward serial loop of odeint's integrate_adaptive(make_controlled(atol, rtol,
// runge_kutta_dopri5)) to the full horizon with a plain observer that computes the angle errors
// and checks the state for non-finite values. The samples are drawn before any timing; each
// variant is timed over all of them, `--repeat` times, and the fastest repetition is reported
// (the machine may be shared).
//
// A second table measures sampled-data control ([control] period, perturb/sampled_control.hpp):
// the same runs with rkf78 to the full horizon, continuous and with a zero-order hold at
// periods from 1 s down to 0.01 s, on the first `--sampled-runs` states. Every sample ends a
// step, so the cost grows like 1/period once the period is below the continuous step size.
//
//   basin_bench [--runs N] [--threads T] [--repeat R] [--seed S] [--omega-sigma SIGMA]
//               [--sampled-runs M]
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "perturb/sampled_control.hpp"
#include "run/odeint.hpp"
#include "run/run.hpp"

namespace {

namespace odeint = boost::numeric::odeint;
using basin::Mat3;
using basin::State;
using basin::Vec3;

constexpr double kRtol = 1e-10, kAtol = 1e-12, kTFinal = 200.0;

basin::RunInput nominal_input() {
  basin::RunInput in;
  in.plant.omega0 = 1.0;
  in.plant.inertia = Vec3(4.0, 5.0, 6.0).asDiagonal();
  in.control.law = basin::Law::full_state;
  in.control.n = Vec3::UnitZ();
  in.control.m = Vec3::UnitY();
  in.control.lambda = 13.0;  // λ = K ω0²
  in.control.kd = 1.0;
  in.control.model_inertia = in.plant.inertia;
  in.integrator.rtol = kRtol;
  in.integrator.atol = kAtol;
  in.integrator.t_final = kTFinal;
  return in;
}

// Uniform attitudes (α = R n, β = R m with R Haar-uniform: a normalised Gaussian quaternion is
// uniform on S³) and normal ω1, from a fixed-seed generator.
std::vector<State> draw_states(std::size_t n, std::uint64_t seed, double omega_sigma,
                               const basin::Controller& c) {
  std::mt19937_64 gen(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<State> xs;
  xs.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double w = normal(gen), x = normal(gen), y = normal(gen), z = normal(gen);
    const Mat3 R = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
    const double w1 = normal(gen), w2 = normal(gen), w3 = normal(gen);
    xs.push_back(basin::make_state(omega_sigma * Vec3(w1, w2, w3), R * c.n, R * c.m));
  }
  return xs;
}

struct RunStats {
  std::int64_t steps = 0, rhs = 0;
  int outcome = 0;
};

// The baseline: odeint used the plain way, to the full horizon.
RunStats baseline_run(const basin::ClosedLoop& loop, const State& x0, double angle_tol) {
  RunStats s;
  std::int64_t rhs = 0;
  auto sys = [&](const State& x, State& dxdt, double t) {
    ++rhs;
    loop(x, dxdt, t);
  };
  const Vec3 n = loop.controller().n, m = loop.controller().m;
  double last_above = 0.0;
  bool finite = true;
  auto observer = [&](const State& x, double t) {
    ++s.steps;
    for (double v : x) finite = finite && std::isfinite(v);
    const double err = std::max(basin::angle_between(basin::alpha_of(x), n),
                                basin::angle_between(basin::beta_of(x), m));
    if (err >= angle_tol) last_above = t;
  };
  State x = x0;
  odeint::integrate_adaptive(
      odeint::make_controlled(kAtol, kRtol, odeint::runge_kutta_dopri5<State>()), sys, x, 0.0,
      kTFinal, 0.1, observer);
  s.steps -= 1;  // the observer also sees the initial state
  s.rhs = rhs;
  s.outcome = !finite                ? static_cast<int>(basin::Outcome::integrator_failure)
              : last_above < kTFinal ? static_cast<int>(basin::Outcome::converged)
                                     : static_cast<int>(basin::Outcome::not_settled);
  return s;
}

struct Variant {
  std::string name;
  std::function<RunStats(const State&)> run;
};

struct Measured {
  double us_per_run = 0.0;
  double steps = 0.0, rhs = 0.0;
  std::array<int, basin::kOutcomeCount> counts{};
};

Measured measure(const Variant& v, const std::vector<State>& xs, int threads, int repeat) {
  std::vector<RunStats> out(xs.size());
  double best = 1e300;
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    if (threads <= 1) {
      for (std::size_t i = 0; i < xs.size(); ++i) out[i] = v.run(xs[i]);
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, xs.size()),
                        [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t i = range.begin(); i != range.end(); ++i)
                            out[i] = v.run(xs[i]);
                        });
    }
    const std::chrono::duration<double> el = std::chrono::steady_clock::now() - t0;
    best = std::min(best, el.count());
  }
  Measured m;
  m.us_per_run = 1e6 * best / static_cast<double>(xs.size());
  for (const RunStats& s : out) {
    m.steps += static_cast<double>(s.steps);
    m.rhs += static_cast<double>(s.rhs);
    ++m.counts[static_cast<std::size_t>(s.outcome)];
  }
  m.steps /= static_cast<double>(xs.size());
  m.rhs /= static_cast<double>(xs.size());
  return m;
}

// "converged 990, not_settled 10": the outcomes that occurred, with their counts.
std::string outcome_list(const Measured& m) {
  std::string out;
  for (int k = 0; k < basin::kOutcomeCount; ++k) {
    if (m.counts[static_cast<std::size_t>(k)] == 0) continue;
    out += std::string(out.empty() ? "" : ", ") + basin::outcome_name(k) + " " +
           std::to_string(m.counts[static_cast<std::size_t>(k)]);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "basin_bench: cost of one closed-loop run (the reference full_state case of docs/MODEL.md)"};
  int runs = 1000, threads = 1, repeat = 1;
  std::uint64_t seed = 1979;
  double omega_sigma = 0.1;
  app.add_option("--runs", runs, "number of runs (random initial states)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "TBB threads (1 = serial loop)")->check(CLI::PositiveNumber);
  app.add_option("--repeat", repeat, "time each variant this many times, report the fastest")
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "seed of the initial states");
  app.add_option("--omega-sigma", omega_sigma, "sigma of each omega_rel component [rad/s]")
      ->check(CLI::NonNegativeNumber);
  int sampled_runs = 200;
  app.add_option("--sampled-runs", sampled_runs, "runs of the sampled-data table (0: leave it out)")
      ->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);

  tbb::global_control gc(tbb::global_control::max_allowed_parallelism,
                         static_cast<std::size_t>(threads));
  const basin::RunInput base = nominal_input();
  const basin::ClosedLoop loop(base.plant, base.control);
  const std::vector<State> xs =
      draw_states(static_cast<std::size_t>(runs), seed, omega_sigma, base.control);

  auto run_variant = [&](basin::Method method, bool early) {
    return [&base, method, early](const State& x0) {
      basin::RunInput in = base;
      in.x0 = x0;
      in.integrator.method = method;
      in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = early;
      const basin::RunResult r = basin::integrate_run(in);
      return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
    };
  };
  const double tol = base.convergence.angle_tol;
  const std::vector<Variant> variants = {
      {"baseline: odeint integrate_adaptive dopri5",
       [&](const State& x0) { return baseline_run(loop, x0, tol); }},
      {"integrate_run dopri5, full horizon", run_variant(basin::Method::dopri5, false)},
      {"integrate_run dopri5, early stop", run_variant(basin::Method::dopri5, true)},
      {"integrate_run rkf78, full horizon", run_variant(basin::Method::rkf78, false)},
      {"integrate_run rkf78, early stop", run_variant(basin::Method::rkf78, true)},
  };

  std::printf(
      "basin_bench: full_state, Theta = diag(4,5,6), omega0 = 1, kd = 1, K = 13, n = e3, m = e2\n"
      "  %d runs, uniform attitudes, omega_rel ~ N(0, %g^2) per component, seed %llu\n"
      "  tau = %g, rtol = %g, atol = %g, angle_tol = 0.1 deg; %d thread(s), best of %d\n\n",
      runs, omega_sigma, static_cast<unsigned long long>(seed), kTFinal, kRtol, kAtol, threads,
      repeat);
  std::printf("%-44s %10s %10s %10s %9s  %s\n", "variant", "us/run", "steps/run", "RHS/run",
              "speedup", "outcomes");
  double baseline_us = 0.0;
  for (const Variant& v : variants) {
    const Measured m = measure(v, xs, threads, repeat);
    if (baseline_us == 0.0) baseline_us = m.us_per_run;
    const std::string outcomes = outcome_list(m);
    std::printf("%-44s %10.1f %10.1f %10.1f %8.2fx  %s\n", v.name.c_str(), m.us_per_run, m.steps,
                m.rhs, baseline_us / m.us_per_run, outcomes.c_str());
    std::fflush(stdout);
  }
  std::printf(
      "\nspeedup = baseline us/run / variant us/run. The baseline's outcome is only 'converged'\n"
      "if the last error above tolerance is before the horizon (no rest or certificate logic).\n");

  if (sampled_runs > 0) {
    const std::vector<State> few(xs.begin(),
                                 xs.begin() + std::min<std::ptrdiff_t>(sampled_runs, runs));
    std::printf(
        "\nsampled-data control (zero-order hold, no delay), rkf78, full horizon, %zu runs\n",
        few.size());
    std::printf("%-28s %10s %10s %10s %9s %12s  %s\n", "period", "us/run", "steps/run", "RHS/run",
                "cost", "us/sample", "outcomes");
    double continuous_us = 0.0;
    for (const double period : {0.0, 1.0, 0.3, 0.1, 0.03, 0.01}) {
      const Variant v{
          "", [&base, period](const State& x0) {
            basin::RunInput in = base;
            in.x0 = x0;
            in.integrator.method = basin::Method::rkf78;
            in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
            if (period > 0.0)
              in.perturbations.items.push_back(
                  std::make_shared<basin::SampledControlTiming>(basin::ControlTiming{period, 0.0}));
            const basin::RunResult r = basin::integrate_run(in);
            return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
          }};
      const Measured m = measure(v, few, threads, repeat);
      if (period == 0.0) continuous_us = m.us_per_run;
      const std::string outcomes = outcome_list(m);
      const std::string label = period == 0.0 ? "continuous" : std::to_string(period) + " s";
      std::printf("%-28s %10.1f %10.1f %10.1f %8.2fx %12.3f  %s\n", label.c_str(), m.us_per_run,
                  m.steps, m.rhs, m.us_per_run / continuous_us,
                  period > 0.0 ? m.us_per_run / (kTFinal / period) : 0.0, outcomes.c_str());
      std::fflush(stdout);
    }
    std::printf(
        "\ncost = us/run relative to continuous control; us/sample = us/run divided by the\n"
        "number of control samples over the horizon.\n");
  }
  return 0;
}
