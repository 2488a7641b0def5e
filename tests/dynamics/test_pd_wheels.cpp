// The baseline law quaternion_pd on the gyrostat plant (plant.model = "gyrostat"), tested as
// physics:
//   1. the wheels realise the commanded torque: H' = −M − I ω' with M the law's torque through
//      the wheel torque and momentum limits (the motors exert M on the body, −M on the wheels);
//   2. with control on and the gravity gradient off (ω0 = 0) the total angular momentum
//      Θ*ω + H is conserved in inertial space, limits acting or not, and a plant whose wheels
//      did not take −M would not conserve it (the check can fail);
//   3. with an exact model the law's ω×H term cancels the wheels' gyroscopic torque: the
//      (ω1, α, β) motion is the rigid PD loop's with inertia Θ* − I, whatever H does;
//   4. the config rules, and runs: a tumbling start is captured, the wheel momentum peak is
//      recorded and kept under its limit.
#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <string>

#include "dynamics/closed_loop.hpp"
#include "io/config_reader.hpp"
#include "model/so3.hpp"
#include "perturb/actuator.hpp"
#include "run/odeint.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

namespace odeint = boost::numeric::odeint;

const Mat3 kTheta = Vec3(4.0, 5.0, 6.0).asDiagonal();
const Vec3 kWheels(0.1, 0.1, 0.1);

ClosedLoop pd_on_wheels(double omega0, const ActuatorLimits* limits) {
  Plant p;
  p.omega0 = omega0;
  p.inertia = kTheta;
  p.wheel_inertia = kWheels;
  p.has_wheels = true;
  Controller c;
  c.law = Law::quaternion_pd;
  c.kp = 2.0;
  c.kd = 3.0;
  c.lambda = 13.0 * omega0 * omega0;
  c.model_inertia = kTheta;
  PerturbationSet set;
  if (limits != nullptr) set.items.push_back(std::make_shared<ActuatorLimit>(*limits));
  return ClosedLoop(p, c, std::move(set));
}

State tumbling(const Vec3& H0) {
  const Mat3 R = axis_angle(Vec3(1.0, 2.0, 3.0).normalized(), 2.5);
  return make_state(Vec3(0.3, -0.2, 0.5), R * Vec3::UnitZ(), R * Vec3::UnitY(), H0, 0.0);
}

// With ω0 = 0 the orbital frame is inertial: the total momentum Θ*ω1 + H in its components
// x = β×α, y = β, z = α.
Vec3 inertial_momentum(const State& x) {
  const Vec3 a = alpha_of(x), b = beta_of(x);
  const Vec3 h = kTheta * omega_rel_of(x) + wheel_momentum_of(x);
  return {h.dot(b.cross(a)), h.dot(b), h.dot(a)};
}

template <class System>
double momentum_drift(System sys, State x, double t_final) {
  const Vec3 h0 = inertial_momentum(x);
  double worst = 0.0;
  odeint::integrate_adaptive(
      odeint::make_controlled(1e-13, 1e-12, odeint::runge_kutta_fehlberg78<State>()), sys, x, 0.0,
      t_final, 1e-3,
      [&](const State& s, double) { worst = std::max(worst, (inertial_momentum(s) - h0).norm()); });
  return worst / h0.norm();
}

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "pd_wheels.toml");
}

std::string study(const std::string& extra) {
  return R"(
[study]
samples = 12
seed = 2024
[plant]
model = "gyrostat"
inertia = [4.0, 5.0, 6.0]
wheel_inertia = [0.1, 0.1, 0.1]
wheel_momentum0 = { dist = "normal", mean = 0.0, sigma = 0.5 }
[control]
law = "quaternion_pd"
kp = 13.0
kd = 3.0
model_inertia = "exact"
[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }
[integrator]
method = "rkf78"
t_final = 200.0
)" + extra;
}

}  // namespace

TEST_CASE("quaternion_pd on wheels: the wheels take the reaction of the commanded torque",
          "[dynamics][pd][gyrostat]") {
  ActuatorLimits limits;
  limits.wheel_torque_max = 0.4;
  limits.wheel_momentum_max = 1.0;
  const ClosedLoop loop = pd_on_wheels(1.0, &limits);
  const LoopConstants& c = loop.constants();
  // H_1 near its limit and growing: the momentum limit acts on that wheel.
  const State x = tumbling(Vec3(0.995, -0.2, 0.1));
  const Vec3 w1 = omega_rel_of(x), a = alpha_of(x), b = beta_of(x), H = wheel_momentum_of(x);
  const Vec3 commanded = loop.torque(w1, a, b, H);
  Vec3 applied = commanded;
  const unsigned acted = loop.perturbations().limit_torque(x, applied);
  CHECK(acted != 0);
  CHECK(applied != commanded);
  State dxdt{};
  loop(x, dxdt, 0.0);
  const Vec3 w1_dot(dxdt[0], dxdt[1], dxdt[2]);
  const Vec3 body_accel = w1_dot + c.w0 * b.cross(w1);  // ω' = ω1' + ω0 β×ω1
  const Vec3 H_dot(dxdt[9], dxdt[10], dxdt[11]);
  CHECK((H_dot + kWheels.cwiseProduct(body_accel) + applied).norm() < 1e-13);
  // The body equation with that torque: (Θ*−I)ω1' = M − ω0(Θ*−I)(β×ω1) − ω×(Θ*ω + H) + 3ω0² α×Θ*α.
  const Vec3 w = w1 + c.w0 * b;
  const Vec3 rhs = applied - w.cross(kTheta * w + H) + 3.0 * c.w0sq * a.cross(kTheta * a);
  CHECK((c.J * (w1_dot + c.w0 * b.cross(w1)) - rhs).norm() < 1e-12);
}

TEST_CASE("quaternion_pd on wheels: total angular momentum is conserved without gravity",
          "[dynamics][pd][gyrostat]") {
  const State x0 = tumbling(Vec3(0.3, -0.2, 0.1));
  const ClosedLoop free = pd_on_wheels(0.0, nullptr);
  ActuatorLimits limits;
  limits.wheel_torque_max = 0.3;
  limits.wheel_momentum_max = 2.0;
  const ClosedLoop limited = pd_on_wheels(0.0, &limits);
  for (const ClosedLoop* loop : {&free, &limited}) {
    const auto sys = [loop](const State& s, State& dxdt, double t) { (*loop)(s, dxdt, t); };
    const double drift = momentum_drift(sys, x0, 40.0);
    INFO("limits: " << !loop->perturbations().empty() << ", relative drift " << drift);
    CHECK(drift < 1e-9);
    // The control did act: the wheels took up momentum.
    State x = x0;
    odeint::integrate_adaptive(
        odeint::make_controlled(1e-12, 1e-12, odeint::runge_kutta_fehlberg78<State>()), sys, x, 0.0,
        40.0, 1e-3);
    CHECK((wheel_momentum_of(x) - wheel_momentum_of(x0)).norm() > 0.5);
  }
  // The negative control: wheels that do not take −M (H' = −I ω' only) break the conservation.
  const auto wrong = [&free](const State& s, State& dxdt, double t) {
    free(s, dxdt, t);
    const Vec3 M = free.torque(omega_rel_of(s), alpha_of(s), beta_of(s), wheel_momentum_of(s));
    for (int i = 0; i < 3; ++i) dxdt[9 + static_cast<std::size_t>(i)] += M[i];
  };
  CHECK(momentum_drift(wrong, x0, 40.0) > 1e-2);
}

TEST_CASE("quaternion_pd on wheels with an exact model moves as the rigid loop of Θ* − I",
          "[dynamics][pd][gyrostat]") {
  const ClosedLoop wheels = pd_on_wheels(1.0, nullptr);
  Plant p = wheels.plant();
  p.has_wheels = false;
  p.wheel_inertia = Vec3::Zero();
  p.inertia = wheels.body_inertia();  // Θ* − I
  Controller c = wheels.controller();
  c.model_inertia = p.inertia;
  const ClosedLoop rigid(p, c);
  State xw = tumbling(Vec3(0.8, -0.5, 0.3));
  State xr = tumbling(Vec3::Zero());
  const auto stepper = [] {
    return odeint::make_controlled(1e-13, 1e-13, odeint::runge_kutta_fehlberg78<State>());
  };
  odeint::integrate_adaptive(
      stepper(), [&](const State& s, State& d, double t) { wheels(s, d, t); }, xw, 0.0, 30.0, 1e-3);
  odeint::integrate_adaptive(
      stepper(), [&](const State& s, State& d, double t) { rigid(s, d, t); }, xr, 0.0, 30.0, 1e-3);
  double diff = 0.0;
  for (std::size_t i = 0; i < 9; ++i) diff = std::max(diff, std::abs(xw[i] - xr[i]));
  INFO("largest difference in (omega1, alpha, beta) after 30 s: " << diff);
  CHECK(diff < 1e-8);
  CHECK(wheel_momentum_of(xw).norm() > 0.1);  // the wheels did move
}

TEST_CASE("quaternion_pd on wheels: config rules and runs", "[config][pd][gyrostat]") {
  const StudyConfig cfg = parse(study(""));
  CHECK(cfg.gyrostat);
  CHECK(cfg.law == Law::quaternion_pd);
  std::string rigid_law = study("");
  const std::string pd = "law = \"quaternion_pd\"\nkp = 13.0";
  rigid_law.replace(rigid_law.find(pd), pd.size(), "law = \"full_state\"");
  CHECK_THROWS_WITH(parse(rigid_law), Catch::Contains("\"gyrostat\" or \"quaternion_pd\""));
  int converged = 0;
  double peak = 0.0;
  for (std::uint64_t i = 0; i < cfg.samples; ++i) {
    const RunRecord r = run_sample(cfg, 0, i);
    converged += r.out.outcome == Outcome::converged;
    peak = std::max(peak, r.out.wheel_momentum_max);
  }
  CHECK(converged == static_cast<int>(cfg.samples));
  CHECK(peak > 1.0);
  // Under a torque and a momentum limit the motors keep to them: the torque never exceeds its
  // limit, and the motors stop speeding a wheel up at its momentum limit, so the peaks fall well
  // below the unlimited ones. (H is the momentum relative to the body, which the body's own
  // acceleration still moves by −I ω' at the limit: it may pass the limit by about I|Δω|, here
  // up to 20 %.)
  const StudyConfig limited =
      parse(study("[actuator]\nwheel_torque_max = 1.0\nwheel_momentum_max = 1.5\n"));
  double limited_time = 0.0;
  for (std::uint64_t i = 0; i < 4; ++i) {
    const RunRecord free = run_sample(cfg, 0, i), r = run_sample(limited, 0, i);
    for (double m : r.out.torque_peak) CHECK(m <= 1.0);
    INFO("sample " << i << ": peak |H| " << r.out.wheel_momentum_max << " limited, "
                   << free.out.wheel_momentum_max << " free");
    CHECK(r.out.wheel_momentum_max < 0.8 * free.out.wheel_momentum_max);
    limited_time += r.out.momentum_limit_time;
  }
  CHECK(limited_time > 0.0);
}
