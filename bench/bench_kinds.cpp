// basin_bench's loop-kinds table: for each loop kind beyond the seed's ideal loop, a plain odeint
// loop written for its reference case, beside the same runs in the lanes (integrate_runs, the
// default method, early stop as a study's default). Every plain loop is odeint used the plain
// way: a hand-written right-hand side under make_controlled(1e-12, 1e-10, runge_kutta_dopri5),
// integrate_adaptive to the horizon, the PlainWatch observer (the two angle errors by atan2, |ω1|
// and a finiteness check after every step; `converged` when inside the tolerance and at rest
// together for a dwell). The cases (bench/README.md):
//
//   sampled    law (1.4), zero-order hold every 0.02 s, no delay, per-axis limit 5 N·m; the plain
//              loop restarts the stepper on every period with the held torque
//   saturated  law (1.4) through a per-axis limit of 5 N·m, continuous
//   gyrostat   law (2.5), Θ* = diag(4, 5, 6), wheels I = 0.1 kg·m², H(0) ~ N(0, 0.5²) per wheel
//   eccentric  law (1.4) on an orbit of e = 0.01 (ν integrated), judged by the instantaneous rule
//              with angle_tol 2° and rate_tol 0.05 rad/s (the forced libration stays inside both)
//   pd         the quaternion PD law, kp = 13, kd = 1, model Θ̂ = Θ
//
// all on the reference plant Θ = diag(4, 5, 6), ω0 = 1, K = 13, kd = 1, n = e3, m = e2, Haar
// attitudes, ω1(0) = 0, τ = 200, rtol 1e-10, atol 1e-12.
#include <Eigen/Geometry>
#include <cstdio>
#include <memory>

#include "bench_common.hpp"
#include "perturb/actuator.hpp"
#include "perturb/sampled_control.hpp"
#include "run/lanes.hpp"
#include "run/odeint.hpp"

namespace bench {

std::vector<RunStats> lanes_of(const std::vector<State>& x0s,
                               const std::function<basin::RunInput(const State&)>& make,
                               int width) {
  std::vector<basin::RunInput> ins;
  ins.reserve(x0s.size());
  for (const State& x0 : x0s) ins.push_back(make(x0));
  std::vector<basin::RunResult> rs(ins.size());
  basin::integrate_runs(ins, rs, width);
  std::vector<RunStats> out(rs.size());
  for (std::size_t i = 0; i < rs.size(); ++i) out[i] = stats_of(rs[i]);
  return out;
}

namespace {

namespace odeint = boost::numeric::odeint;

constexpr double kSamplePeriod = 0.02, kSampleLimit = 5.0, kSaturationLimit = 5.0;
constexpr double kWheelInertia = 0.1, kWheelSigma = 0.5;
constexpr double kEccentricity = 0.01, kEccTolDeg = 2.0, kEccRateTol = 0.05;
constexpr double kKp = 13.0;

Vec3 clip(Vec3 M, double limit) {
  for (int i = 0; i < 3; ++i) M[i] = std::clamp(M[i], -limit, limit);
  return M;
}

// ω1', α', β' into d[0..8].
void store_rates(double* d, const Vec3& w1_dot, const Vec3& a_dot, const Vec3& b_dot) {
  for (int i = 0; i < 3; ++i) {
    d[i] = w1_dot[i];
    d[3 + i] = a_dot[i];
    d[6 + i] = b_dot[i];
  }
}

using P9 = std::array<double, 9>;
using P10 = std::array<double, 10>;
using P12 = std::array<double, 12>;

template <class X>
X plain_state(const State& x0) {
  X x{};
  for (std::size_t i = 0; i < x.size() && i < 9; ++i) x[i] = x0[i];
  return x;
}

// One plain integrate_adaptive of `rhs` from t0 to t1 (dopri5, the reference tolerances).
template <class X, class Rhs>
void plain_leg(const Rhs& rhs, X& x, double t0, double t1, double dt0, PlainWatch& watch) {
  odeint::integrate_adaptive(odeint::make_controlled(kAtol, kRtol, odeint::runge_kutta_dopri5<X>()),
                             rhs, x, t0, t1, dt0, [&watch](const X& y, double t) { watch(y, t); });
}

struct HeldRhs {
  std::int64_t* count;
  Vec3 M;
  void operator()(const P9& x, P9& d, double /*t*/) const {
    ++*count;
    rigid_rates(x.data(), M, d.data());
  }
};

// The plain loop of sampled-data control: the torque of law (1.4) at each sample, clipped per
// axis, held over the period while odeint integrates it, restarted on every period.
RunStats sampled_plain(const State& x0) {
  std::int64_t rhs = 0;
  PlainWatch watch{basin::kPi / 1800.0};
  P9 x = plain_state<P9>(x0);
  const auto periods = static_cast<std::int64_t>(std::llround(kTFinal / kSamplePeriod));
  for (std::int64_t k = 0; k < periods; ++k) {
    const double t0 = static_cast<double>(k) * kSamplePeriod;
    const double t1 = k + 1 == periods ? kTFinal : static_cast<double>(k + 1) * kSamplePeriod;
    plain_leg(HeldRhs{&rhs, clip(law14(x.data()), kSampleLimit)}, x, t0, t1, kSamplePeriod, watch);
  }
  return watch.stats(rhs, periods);
}

struct SaturatedRhs {
  std::int64_t* count;
  void operator()(const P9& x, P9& d, double /*t*/) const {
    ++*count;
    rigid_rates(x.data(), clip(law14(x.data()), kSaturationLimit), d.data());
  }
};

// Law (2.5) on the gyrostat: x = (ω1, α, β, H), J = Θ* − I,
//   M = law (1.4)'s − ω0 I(β×ω1) + ω0 β×H,
//   J ω1' = M − ω×(Θ*ω + H) + 3ω0² α×Θ*α − ω0 J(β×ω1),  H' = −M − I(ω1' + ω0 β×ω1).
struct GyrostatRhs {
  std::int64_t* count;
  void operator()(const P12& x, P12& d, double /*t*/) const {
    ++*count;
    const Vec3 w1(x[0], x[1], x[2]), a(x[3], x[4], x[5]), b(x[6], x[7], x[8]),
        H(x[9], x[10], x[11]);
    const Vec3 theta(kA, kB, kC), I = Vec3::Constant(kWheelInertia);
    const Vec3 bxw1 = b.cross(w1);
    const Vec3 M = law14(x.data()) - kW0 * I.cwiseProduct(bxw1) + kW0 * b.cross(H);
    const Vec3 w = w1 + kW0 * b;
    const Vec3 T =
        M - w.cross(theta.cwiseProduct(w) + H) + 3.0 * kW0 * kW0 * a.cross(theta.cwiseProduct(a));
    const Vec3 w1_dot = T.cwiseQuotient(theta - I) - kW0 * bxw1;
    const Vec3 H_dot = -M - I.cwiseProduct(w1_dot + kW0 * bxw1);
    store_rates(d.data(), w1_dot, a.cross(w1), bxw1);
    for (std::size_t i = 0; i < 3; ++i) d[9 + i] = H_dot[static_cast<int>(i)];
  }
};

// Law (1.4) on an eccentric orbit: x = (ω1, α, β, ν), q = 1 + e cos ν, ν' = n q²/(1 − e²)^(3/2),
// ν'' = −2e sin ν ν'·n q/(1 − e²)^(3/2), 3μ/r³ = 3n² q³/(1 − e²)³, ω = ω1 + ν'β,
//   Θ ω1' = M − ω×Θω + (3μ/r³) α×Θα − ν' Θ(β×ω1) − ν'' Θβ.
struct EccentricRhs {
  std::int64_t* count;
  void operator()(const P10& x, P10& d, double /*t*/) const {
    ++*count;
    const double e = kEccentricity, one_e2 = 1.0 - e * e;
    const double rate = kW0 / (one_e2 * std::sqrt(one_e2));
    const double ggc = 3.0 * kW0 * kW0 / (one_e2 * one_e2 * one_e2);
    const double q = 1.0 + e * std::cos(x[9]);
    const double nu_dot = rate * q * q;
    const double nu_ddot = -2.0 * e * std::sin(x[9]) * rate * q * nu_dot;
    const Vec3 w1(x[0], x[1], x[2]), a(x[3], x[4], x[5]), b(x[6], x[7], x[8]);
    const Vec3 theta(kA, kB, kC);
    const Vec3 w = w1 + nu_dot * b, bxw1 = b.cross(w1);
    const Vec3 T = law14(x.data()) - w.cross(theta.cwiseProduct(w)) +
                   ggc * q * q * q * a.cross(theta.cwiseProduct(a));
    const Vec3 w1_dot = T.cwiseQuotient(theta) - nu_dot * bxw1 - nu_ddot * b;
    store_rates(d.data(), w1_dot, a.cross(w1), bxw1);
    d[9] = nu_dot;
  }
};

// The quaternion PD law (dynamics/laws/quaternion_pd.hpp) with Θ̂ = Θ, n = e3, m = e2:
//   M = 2 kp sgn(q0) q_v − kd ω1 + ω×Θω − 3ω0² α×Θα, (q0, q_v) of R = [α β α×β][n m n×m]ᵀ.
struct PdRhs {
  std::int64_t* count;
  void operator()(const P9& x, P9& d, double /*t*/) const {
    ++*count;
    const Vec3 w1(x[0], x[1], x[2]), a(x[3], x[4], x[5]), b(x[6], x[7], x[8]);
    const Vec3 theta(kA, kB, kC), n = Vec3::UnitZ(), m = Vec3::UnitY();
    Mat3 body, target;
    body << a, b, a.cross(b);
    target << n, m, n.cross(m);
    const Eigen::Quaterniond q(Mat3(body * target.transpose()));
    const double sign = q.w() >= 0.0 ? 1.0 : -1.0;
    const Vec3 w = w1 + kW0 * b;
    const Vec3 M = 2.0 * kKp * sign * q.vec() - kKd * w1 + w.cross(theta.cwiseProduct(w)) -
                   3.0 * kW0 * kW0 * a.cross(theta.cwiseProduct(a));
    rigid_rates(x.data(), M, d.data());
  }
};

template <class X, class Rhs>
RunStats plain_run(const State& x0, double angle_tol,
                   double rate_tol = basin::ConvergenceOptions{}.rate_tol) {
  std::int64_t rhs = 0;
  PlainWatch watch{angle_tol, rate_tol};
  X x = plain_state<X>(x0);
  if constexpr (std::is_same_v<X, P12>)
    for (std::size_t i = 9; i < 12; ++i) x[i] = x0[i];
  plain_leg(Rhs{&rhs}, x, 0.0, kTFinal, 0.1, watch);
  return watch.stats(rhs, 1);
}

}  // namespace

std::vector<KindCase> loop_kinds() {
  const double tol = basin::kPi / 1800.0;  // 0.1°, the study default
  const auto base = [](const State& x0) {  // a rigid plant: no wheel momentum
    basin::RunInput in = nominal_input();
    in.x0 = x0;
    for (std::size_t i = 9; i < 12; ++i) in.x0[i] = 0.0;
    return in;
  };
  const auto limit = [](double torque_max) {
    basin::ActuatorLimits l;
    l.torque_max = torque_max;
    return std::make_shared<basin::ActuatorLimit>(l);
  };
  std::vector<KindCase> out;
  out.push_back({"sampled", sampled_plain, [=](const State& x0) {
                   basin::RunInput in = base(x0);
                   in.perturbations.items.push_back(std::make_shared<basin::SampledControlTiming>(
                       basin::ControlTiming{kSamplePeriod, 0.0}));
                   in.perturbations.items.push_back(limit(kSampleLimit));
                   return in;
                 }});
  out.push_back({"saturated", [=](const State& x0) { return plain_run<P9, SaturatedRhs>(x0, tol); },
                 [=](const State& x0) {
                   basin::RunInput in = base(x0);
                   in.perturbations.items.push_back(limit(kSaturationLimit));
                   return in;
                 }});
  out.push_back({"gyrostat", [=](const State& x0) { return plain_run<P12, GyrostatRhs>(x0, tol); },
                 [=](const State& x0) {
                   basin::RunInput in = base(x0);
                   for (std::size_t i = 9; i < 12; ++i) in.x0[i] = x0[i];
                   in.plant.has_wheels = true;
                   in.plant.wheel_inertia = Vec3::Constant(kWheelInertia);
                   in.control.law = basin::Law::gyrostat;
                   return in;
                 }});
  out.push_back({"eccentric",
                 [=](const State& x0) {
                   return plain_run<P10, EccentricRhs>(x0, kEccTolDeg * basin::kPi / 180.0,
                                                       kEccRateTol);
                 },
                 [=](const State& x0) {
                   basin::RunInput in = base(x0);
                   in.plant.eccentricity = kEccentricity;
                   in.convergence.rule = basin::ConvergenceRule::instantaneous;
                   in.convergence.angle_tol = kEccTolDeg * basin::kPi / 180.0;
                   in.convergence.rate_tol = kEccRateTol;
                   return in;
                 }});
  out.push_back({"pd", [=](const State& x0) { return plain_run<P9, PdRhs>(x0, tol); },
                 [=](const State& x0) {
                   basin::RunInput in = base(x0);
                   in.control.law = basin::Law::quaternion_pd;
                   in.control.kp = kKp;
                   return in;
                 }});
  return out;
}

std::vector<State> kind_states(std::size_t runs, std::uint64_t seed) {
  std::vector<State> xs = draw_states(runs, seed, 0.0, nominal_input().control);
  // The gyrostat's wheel momenta, from a generator of their own (the other kinds ignore them).
  std::mt19937_64 gen(seed + 1);
  std::normal_distribution<double> normal(0.0, kWheelSigma);
  for (State& x : xs)
    for (std::size_t i = 9; i < 12; ++i) x[i] = normal(gen);
  return xs;
}

void kinds_table(int runs, int repeat, std::uint64_t seed, const std::string& only) {
  const std::vector<State> xs = kind_states(static_cast<std::size_t>(runs), seed);
  std::printf(
      "\nloop kinds: %d runs each, the plain odeint dopri5 loop of each kind against the same runs "
      "in lanes\n(default method, early stop), best of %d interleaved rounds\n",
      runs, repeat);
  std::printf("| %-44s | %9s | %9s | %9s | %7s | %s |\n", "variant", "us/run", "RHS/run",
              "steps/run", "ratio", "outcomes");
  std::printf("| --- | ---: | ---: | ---: | ---: | --- |\n");
  for (const KindCase& k : loop_kinds()) {
    if (std::string(k.name).find(only) == std::string::npos) continue;
    const auto make = k.make;
    const std::vector<Variant> vs = {
        {std::string(k.name) + ": plain loop, odeint dopri5", k.plain},
        {std::string(k.name) + ": integrate_runs, " + std::to_string(basin::lane_width()) +
             " lanes",
         nullptr, [make](const std::vector<State>& x0s) { return lanes_of(x0s, make, 0); }},
        {std::string(k.name) + ": integrate_run, 1 lane",
         [make](const State& x0) { return stats_of(basin::integrate_run(make(x0))); }},
    };
    const std::vector<Measured> m = measure_rounds({&vs[0], &vs[1], &vs[2]}, xs, repeat);
    for (std::size_t i = 0; i < vs.size(); ++i) {
      const std::string outcomes = outcome_list(m[i]);
      std::printf("| %-44s | %9.1f | %9.0f | %9.1f | %6.2fx | %s |\n", vs[i].name.c_str(),
                  m[i].us_per_run, m[i].rhs, m[i].steps, m[0].us_per_run / m[i].us_per_run,
                  outcomes.c_str());
    }
    std::fflush(stdout);
  }
}

}  // namespace bench
