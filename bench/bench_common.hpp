// What the tables of basin_bench share (bench_run.cpp, bench_kinds.cpp, bench_flops.cpp): the
// reference case's constants, its initial states, a variant's timing in interleaved rounds.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "model/keywords.hpp"
#include "run/run.hpp"

namespace bench {

using basin::Mat3;
using basin::State;
using basin::Vec3;

// The reference case of docs/MODEL.md#reference-case.
inline constexpr double kRtol = 1e-10, kAtol = 1e-12, kTFinal = 200.0;
inline constexpr double kA = 4.0, kB = 5.0, kC = 6.0, kW0 = 1.0, kKd = 1.0, kLambda = 13.0;

inline basin::RunInput nominal_input() {
  basin::RunInput in;
  in.plant.omega0 = kW0;
  in.plant.inertia = Vec3(kA, kB, kC).asDiagonal();
  in.control.law = basin::Law::full_state;
  in.control.n = Vec3::UnitZ();
  in.control.m = Vec3::UnitY();
  in.control.lambda = kLambda;  // λ = K ω0²
  in.control.kd = kKd;
  in.control.model_inertia = in.plant.inertia;
  in.integrator.rtol = kRtol;
  in.integrator.atol = kAtol;
  in.integrator.t_final = kTFinal;
  return in;
}

// Law (1.4) for n = e3, m = e2, Θ̂ = Θ = diag(A, B, C): M = −kd ω1 − 3ω0² α×Θn + ω0² β×Θm
// + λ m×β, with Θn = (0, 0, C), Θm = (0, B, 0).
inline Vec3 law14(const double* x) {
  const double w1x = x[0], w1y = x[1], w1z = x[2], ax = x[3], ay = x[4], bx = x[6], bz = x[8];
  const double g = 3.0 * kW0 * kW0, q = kW0 * kW0;
  return {-kKd * w1x - g * (ay * kC) + q * (-bz * kB) + kLambda * bz, -kKd * w1y - g * (-ax * kC),
          -kKd * w1z + q * (bx * kB) - kLambda * bx};
}

// The rigid plant on its circular orbit for the applied torque M:
//   Θ ω1' = M − ω×Θω + 3ω0² α×Θα − ω0 Θ(β×ω1),  α' = α×ω1,  β' = β×ω1,  ω = ω1 + ω0 β.
inline void rigid_rates(const double* x, const Vec3& M, double* d) {
  const double w1x = x[0], w1y = x[1], w1z = x[2], ax = x[3], ay = x[4], az = x[5];
  const double bx = x[6], by = x[7], bz = x[8];
  const double wx = w1x + kW0 * bx, wy = w1y + kW0 * by, wz = w1z + kW0 * bz;
  const double g = 3.0 * kW0 * kW0;
  const double Tx = M[0] - (wy * kC * wz - wz * kB * wy) + g * (ay * kC * az - az * kB * ay);
  const double Ty = M[1] - (wz * kA * wx - wx * kC * wz) + g * (az * kA * ax - ax * kC * az);
  const double Tz = M[2] - (wx * kB * wy - wy * kA * wx) + g * (ax * kB * ay - ay * kA * ax);
  const double cx = by * w1z - bz * w1y, cy = bz * w1x - bx * w1z, cz = bx * w1y - by * w1x;
  d[0] = Tx / kA - kW0 * cx;
  d[1] = Ty / kB - kW0 * cy;
  d[2] = Tz / kC - kW0 * cz;
  d[3] = ay * w1z - az * w1y;
  d[4] = az * w1x - ax * w1z;
  d[5] = ax * w1y - ay * w1x;
  d[6] = cx;
  d[7] = cy;
  d[8] = cz;
}

// Uniform attitudes (α = R n, β = R m with R Haar-uniform: a normalised Gaussian quaternion is
// uniform on S³) and normal ω1, from a fixed-seed generator.
inline std::vector<State> draw_states(std::size_t n, std::uint64_t seed, double omega_sigma,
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

inline RunStats stats_of(const basin::RunResult& r) {
  return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
}

// The plain loops' observer: the two angle errors (atan2), |ω1| and a check for non-finite
// values after every step; the outcome is `converged` when the run was inside the tolerance and
// below the rest rate together for a dwell (the instantaneous rule, without its certificate and
// at-rest analysis), else `not_settled` (`integrator_failure` for a non-finite state).
struct PlainWatch {
  double angle_tol;
  double rate_tol = basin::ConvergenceOptions{}.rate_tol;
  double dwell = basin::ConvergenceOptions{}.dwell;
  double since = basin::kNaN;  // inside and at rest since
  bool settled = false, finite = true;
  std::int64_t steps = 0;
  template <class X>
  void operator()(const X& y, double t) {
    ++steps;
    for (double v : y) finite = finite && std::isfinite(v);
    const Vec3 w1(y[0], y[1], y[2]), a(y[3], y[4], y[5]), b(y[6], y[7], y[8]);
    const double err =
        std::max(basin::angle_between(a, Vec3::UnitZ()), basin::angle_between(b, Vec3::UnitY()));
    if (!(err < angle_tol && w1.norm() < rate_tol))
      since = basin::kNaN;
    else if (std::isnan(since))
      since = t;
    if (t - since >= dwell) settled = true;
  }
  RunStats stats(std::int64_t rhs, std::int64_t observed_starts) const {
    RunStats s;
    s.steps = steps - observed_starts;  // the observer also sees each start state
    s.rhs = rhs;
    s.outcome = !finite   ? static_cast<int>(basin::Outcome::integrator_failure)
                : settled ? static_cast<int>(basin::Outcome::converged)
                          : static_cast<int>(basin::Outcome::not_settled);
    return s;
  }
};

struct Variant {
  std::string name;
  std::function<RunStats(const State&)> run;                                  // one run, or
  std::function<std::vector<RunStats>(const std::vector<State>&)> run_all{};  // all at once
};

struct Measured {
  double us_per_run = 0.0;
  double steps = 0.0, rhs = 0.0;
  std::array<int, basin::kOutcomeCount> counts{};
};

// One timing of v over all of xs (seconds); its runs' statistics in `out`.
inline double time_once(const Variant& v, const std::vector<State>& xs,
                        std::vector<RunStats>& out) {
  out.resize(xs.size());
  const auto t0 = std::chrono::steady_clock::now();
  if (v.run_all)
    out = v.run_all(xs);
  else
    for (std::size_t i = 0; i < xs.size(); ++i) out[i] = v.run(xs[i]);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

inline Measured measured(double best_seconds, const std::vector<RunStats>& out) {
  Measured m;
  m.us_per_run = 1e6 * best_seconds / static_cast<double>(out.size());
  for (const RunStats& s : out) {
    m.steps += static_cast<double>(s.steps);
    m.rhs += static_cast<double>(s.rhs);
    ++m.counts[static_cast<std::size_t>(s.outcome)];
  }
  m.steps /= static_cast<double>(out.size());
  m.rhs /= static_cast<double>(out.size());
  return m;
}

// Every variant timed `repeat` times in interleaved rounds (each round times each variant
// once), the fastest timing of each kept: on a shared machine whose speed drifts over seconds,
// every variant then gets its timings from the same stretches of time as the others, so a slow
// stretch cannot fall on one variant alone and skew the ratios between them.
inline std::vector<Measured> measure_rounds(const std::vector<const Variant*>& vs,
                                            const std::vector<State>& xs, int repeat) {
  std::vector<double> best(vs.size(), 1e300);
  std::vector<std::vector<RunStats>> out(vs.size());
  for (int r = 0; r < repeat; ++r)
    for (std::size_t i = 0; i < vs.size(); ++i)
      best[i] = std::min(best[i], time_once(*vs[i], xs, out[i]));
  std::vector<Measured> m;
  for (std::size_t i = 0; i < vs.size(); ++i) m.push_back(measured(best[i], out[i]));
  return m;
}

// One variant, the fastest of `repeat` timings.
inline Measured measure(const Variant& v, const std::vector<State>& xs, int repeat) {
  return measure_rounds({&v}, xs, repeat).front();
}

// "converged 990, not_settled 10": the outcomes that occurred, with their counts.
inline std::string outcome_list(const Measured& m) {
  std::string out;
  for (int k = 0; k < basin::kOutcomeCount; ++k) {
    if (m.counts[static_cast<std::size_t>(k)] == 0) continue;
    out += std::string(out.empty() ? "" : ", ") + basin::outcome_name(k) + " " +
           std::to_string(m.counts[static_cast<std::size_t>(k)]);
  }
  return out;
}

// integrate_runs over the runs `make(x0)` builds, at `width` lanes (0: the widest).
std::vector<RunStats> lanes_of(const std::vector<State>& x0s,
                               const std::function<basin::RunInput(const State&)>& make, int width);

// The loop kinds beyond the seed's ideal loop (bench_kinds.cpp): each one's plain odeint loop and
// the same run for integrate_runs.
struct KindCase {
  const char* name;
  std::function<RunStats(const State&)> plain;
  std::function<basin::RunInput(const State&)> make;
};
std::vector<KindCase> loop_kinds();
// The reference states of the kinds: draw_states, with the gyrostat's wheel momenta.
std::vector<State> kind_states(std::size_t runs, std::uint64_t seed);

// The loop-kinds table (bench_kinds.cpp): each kind's plain odeint loop and its runs in lanes.
void kinds_table(int runs, int repeat, std::uint64_t seed, const std::string& only);

// The kernel's operation count and FLOP rate against the FMA peak (bench_flops.cpp).
void flops_table(int runs, int repeat, std::uint64_t seed);

}  // namespace bench
