// An eccentric orbit ([orbit] eccentricity) and the textbook baseline law quaternion_pd, tested
// as physics:
//   1. e = 0 written out is the circular loop bit for bit;
//   2. with control and gravity gradient off, the inertial angular momentum is conserved on an
//      eccentric orbit (e = 0.3, two orbits), which checks ν' and the ν'' term of the body
//      equation (docs/MODEL.md#eccentric-orbit);
//   3. the forced pitch libration of law (1.4) at the target equals the linearised result
//      B·2eω0²/|k − Bω0² + i kd ω0|, k = 3ω0²A, to 1% for small e;
//   4. quaternion_pd: its small-error torque is kp δθ − kd ω1 (plus the compensation, zero at
//      rest on the target), the sign rule flips it across 180°, the target is its only rest
//      point, and it captures every tumbling start of the reference plant;
//   5. the config rules of both.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <complex>
#include <cstring>
#include <string>

#include "dynamics/closed_loop.hpp"
#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "model/so3.hpp"
#include "run/odeint.hpp"
#include "study/sample.hpp"
#include "support/reference_case.hpp"

using namespace basin;

namespace {

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "inline.toml");
}

std::string study(const std::string& orbit, const std::string& control,
                  const std::string& extra = "") {
  return "[study]\nsamples = 8\nseed = 41\n[orbit]\n" + orbit +
         "\n[plant]\ninertia = [4.0, 5.0, 6.0]\n[control]\nn = [0.0, 0.0, 1.0]\n"
         "m = [0.0, 1.0, 0.0]\n" +
         control + "\n[integrator]\nmethod = \"rkf78\"\nt_final = 100.0\n" + extra;
}

// Cancels the plant's gravity-gradient torque exactly (on any orbit), so that the body is
// torque-free in inertial space.
class CancelGravityGradient final : public Perturbation {
 public:
  explicit CancelGravityGradient(const LoopConstants& c) : c_(c) {}
  const char* name() const override { return "cancel_gg"; }
  void add_external_torque(double /*t*/, const State& x, Vec3& torque) const override {
    const double q = 1.0 + c_.e * std::cos(x[kNuIndex]);
    const double gg = c_.eccentric ? c_.ecc_gg * q * q * q : 3.0 * c_.w0sq;
    const Vec3 a = alpha_of(x);
    torque -= gg * a.cross(c_.theta * a);
  }

 private:
  const LoopConstants& c_;
};

// The body's angular momentum in inertial components: body → orbital (x = β×α, y = β, z = α),
// then orbital → inertial, a rotation by ν about the orbit normal y.
Vec3 inertial_momentum(const LoopConstants& c, const State& x) {
  const Vec3 a = alpha_of(x), b = beta_of(x), w1 = omega_rel_of(x);
  const double nu = x[kNuIndex];
  const double q = 1.0 + c.e * std::cos(nu);
  const Vec3 w = w1 + c.ecc_rate * q * q * b;
  const Vec3 L = c.theta * w;
  const Vec3 L_orbital(L.dot(b.cross(a)), L.dot(b), L.dot(a));
  return Eigen::AngleAxisd(nu, Vec3::UnitY()).toRotationMatrix() * L_orbital;
}

}  // namespace

TEST_CASE("eccentric orbit: e = 0 written out is the circular loop bit for bit",
          "[dynamics][eccentric]") {
  const StudyConfig plain = parse(study("omega0 = 1.0", "law = \"full_state\""));
  const StudyConfig zero = parse(study("omega0 = 1.0\neccentricity = 0.0", "law = \"full_state\""));
  for (std::uint64_t i = 0; i < plain.samples; ++i) {
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord b = run_sample(zero, 0, i);
    CHECK(std::memcmp(&a.out, &b.out, sizeof(RunOutputs)) == 0);
  }
}

TEST_CASE("eccentric orbit: torque-free, the inertial angular momentum is conserved",
          "[dynamics][eccentric]") {
  Plant plant = test::reference_plant();
  plant.eccentricity = 0.3;
  Controller control = test::reference_control();
  const LoopConstants c(plant, control);
  REQUIRE(c.eccentric);
  PerturbationSet p;
  p.items.push_back(std::make_shared<CancelGravityGradient>(c));
  const Mat3 R = axis_angle(Vec3(1.0, 2.0, 3.0).normalized(), 1.0);
  State x =
      make_state(Vec3(0.3, -0.2, 0.5), R * Vec3::UnitZ(), R * Vec3::UnitY(), Vec3::Zero(), 0.4);
  // No actuator torque at all: the plant alone, with the gravity gradient cancelled.
  auto sys = [&](const State& s, State& dxdt, double t) {
    plant_rhs<External::actual>(c, &p, s, Vec3::Zero(), dxdt, t);
  };
  const Vec3 L0 = inertial_momentum(c, x);
  double worst = 0.0;
  boost::numeric::odeint::integrate_adaptive(
      boost::numeric::odeint::make_controlled(
          1e-13, 1e-12, boost::numeric::odeint::runge_kutta_fehlberg78<State>()),
      sys, x, 0.0, 2.0 * kTwoPi, 1e-3, [&](const State& s, double) {
        worst = std::max(worst, (inertial_momentum(c, s) - L0).norm());
      });
  INFO("|L0| = " << L0.norm() << ", worst drift " << worst << ", nu at the end " << x[kNuIndex]);
  CHECK(worst < 1e-9 * L0.norm());
  // Two orbits: ν advanced by 4π (Kepler's mean motion is ω0).
  CHECK(x[kNuIndex] - 0.4 == Approx(2.0 * kTwoPi).epsilon(1e-9));
  // The negative control: the same body equation without its ν''β term drifts by orders of
  // magnitude more, so the check above can fail.
  State y =
      make_state(Vec3(0.3, -0.2, 0.5), R * Vec3::UnitZ(), R * Vec3::UnitY(), Vec3::Zero(), 0.4);
  auto wrong = [&](const State& s, State& dxdt, double t) {
    plant_rhs<External::actual>(c, &p, s, Vec3::Zero(), dxdt, t);
    const double nu = s[kNuIndex];
    const double q = 1.0 + c.e * std::cos(nu);
    const double nu_ddot = -2.0 * c.e * std::sin(nu) * c.ecc_rate * q * (c.ecc_rate * q * q);
    for (int i = 0; i < 3; ++i) dxdt[static_cast<std::size_t>(i)] += nu_ddot * s[6 + i];
  };
  double worst_wrong = 0.0;
  boost::numeric::odeint::integrate_adaptive(
      boost::numeric::odeint::make_controlled(
          1e-13, 1e-12, boost::numeric::odeint::runge_kutta_fehlberg78<State>()),
      wrong, y, 0.0, 2.0 * kTwoPi, 1e-3, [&](const State& s, double) {
        worst_wrong = std::max(worst_wrong, (inertial_momentum(c, s) - L0).norm());
      });
  INFO("without the nu'' term: worst drift " << worst_wrong);
  CHECK(worst_wrong > 1e-3 * L0.norm());
}

TEST_CASE("eccentric orbit: the forced pitch libration of law (1.4) is the linear response",
          "[dynamics][eccentric]") {
  // Θ = diag(4,5,6), n = e3, m = e2, K = 13, kd = 3, starting at rest on the target. The orbital
  // frame's non-uniform rate forces pitch with B ν'' ≈ −2eω0² B sin(ω0 t); the pitch stiffness
  // of law (1.4) is k = 3ω0²A. Amplitude: B·2eω0² / |k − Bω0² + i kd ω0|.
  for (const double e : {0.001, 0.002}) {
    StudyConfig cfg = parse(
        study("omega0 = 1.0\neccentricity = " + std::to_string(e), "law = \"full_state\"\nkd = 3.0",
              "rtol = 1e-11\natol = 1e-13\n[convergence]\nearly_stop = false\n"
              "[initial]\nattitude = { dist = \"ball\", max_angle_deg = 1e-9 }\n"
              "omega_rel = [0.0, 0.0, 0.0]\n"));
    cfg.integrator.t_final = 200.0;
    const RunRecord r = run_sample(cfg, 0, 0);
    const double A = 4.0, B = 5.0, kd = 3.0, w0 = 1.0;
    const double predicted =
        B * 2.0 * e * w0 * w0 /
        std::abs(std::complex<double>(3.0 * w0 * w0 * A - B * w0 * w0, kd * w0));
    INFO("e = " << e << ": pitch amplitude " << r.out.err_n_max_window << ", predicted "
                << predicted);
    CHECK(r.out.err_n_max_window == Approx(predicted).epsilon(0.01));
    CHECK(r.out.err_m_max_window < 1e-6 * predicted);     // the libration is pure pitch
    CHECK(r.out.window_start == Approx(200.0 - kTwoPi));  // the last orbit
  }
}

TEST_CASE("periodic disturbance: the forced pitch response is the linear response",
          "[dynamics][disturbance]") {
  // A body torque T_y = a cos(ω0 t + φ) about the pitch axis at the target of law (1.4):
  // amplitude a / |k − Bω0² + i kd ω0|, k = 3ω0²A, whatever the phase; and on an eccentric
  // orbit it follows the true anomaly instead (checked by its record and a different response).
  for (const double phase : {0.0, 60.0}) {
    StudyConfig cfg =
        parse(study("omega0 = 1.0", "law = \"full_state\"\nkd = 3.0",
                    "rtol = 1e-11\natol = 1e-13\n[convergence]\nearly_stop = false\n"
                    "[initial]\nattitude = { dist = \"ball\", max_angle_deg = 1e-9 }\n"
                    "omega_rel = [0.0, 0.0, 0.0]\n[disturbance]\n"
                    "torque_periodic = { amplitude = [0.0, 0.05, 0.0], phase_deg = [0.0, " +
                        std::to_string(phase) + ", 0.0] }\n"));
    cfg.integrator.t_final = 200.0;
    const RunRecord r = run_sample(cfg, 0, 0);
    const double predicted = 0.05 / std::abs(std::complex<double>(12.0 - 5.0, 3.0));
    INFO("phase " << phase << ": response " << r.out.err_n_max_window << ", predicted "
                  << predicted);
    CHECK(r.out.err_n_max_window == Approx(predicted).epsilon(0.01));
    CHECK(r.perturbation[7] == 0.05);    // recorded amplitude (y)
    CHECK(r.perturbation[10] == phase);  // recorded phase (y) [deg]
  }
  CHECK_THROWS_WITH(
      parse(study("omega0 = 1.0", "law = \"full_state\"",
                  "[disturbance]\ntorque_periodic = { amplitude = [0.1, 0.0, 0.0], phase = 3 }\n")),
      Catch::Contains("disturbance.torque_periodic.phase"));
}

TEST_CASE("quaternion_pd: the torque, the sign rule and the single rest point", "[dynamics][pd]") {
  const Plant plant = test::reference_plant();
  Controller control = test::reference_control(Law::quaternion_pd);
  control.kp = 7.0;
  control.kd = 2.0;
  const ClosedLoop loop(plant, control);
  // At rest on the target the compensation cancels gyroscopic and gravity-gradient torques.
  State dx{};
  loop(make_state(Vec3::Zero(), control.n, control.m), dx, 0.0);
  CHECK(Vec3(dx[0], dx[1], dx[2]).norm() < 1e-14);
  // A small error δθ and rate ω1: torque = kp δθ − kd ω1 + compensation.
  const Vec3 d(1e-4, -2e-4, 1.5e-4), w1(1e-3, 2e-3, -1e-3);
  const Mat3 R = rotation_exp(d);
  const Vec3 a = R * control.n, b = R * control.m;
  const Vec3 w = w1 + b;
  const Vec3 comp = w.cross(plant.inertia * w) - 3.0 * a.cross(plant.inertia * a);
  const Vec3 M = loop.torque(w1, a, b, Vec3::Zero());
  CHECK((M - comp - (control.kp * d - control.kd * w1)).norm() < 1e-10);
  // Across 180°: the same attitude error reached from either side gives opposite torques.
  const Vec3 axis = Vec3(1.0, 1.0, 0.0).normalized();
  const Mat3 Rp = axis_angle(axis, kPi - 1e-6), Rm = axis_angle(axis, kPi + 1e-6);
  const Vec3 Mp = loop.torque(Vec3::Zero(), Rp * control.n, Rp * control.m, Vec3::Zero());
  const Vec3 Mm = loop.torque(Vec3::Zero(), Rm * control.n, Rm * control.m, Vec3::Zero());
  const Vec3 cp = -3.0 * (Rp * control.n).cross(plant.inertia * (Rp * control.n));
  const Vec3 cm = -3.0 * (Rm * control.n).cross(plant.inertia * (Rm * control.n));
  CHECK(((Mp - cp) + (Mm - cm)).norm() < 1e-4);
  CHECK((Mp - cp).norm() == Approx(2.0 * control.kp).epsilon(1e-6));
  // The target is the only rest point; the report says the Morse count does not apply.
  const EquilibriaReport rep = find_equilibria(plant, control);
  REQUIRE(rep.equilibria.size() == 1);
  CHECK(rep.equilibria[0].is_target);
  CHECK(rep.equilibria[0].n_unstable == 0);
  CHECK(rep.morse_ok);
  CHECK(rep.morse_message.find("discontinuous") != std::string::npos);
  CHECK_FALSE(loop.certificate_applies());
}

TEST_CASE("quaternion_pd captures every tumbling start of the reference plant", "[dynamics][pd]") {
  StudyConfig cfg = parse(study("omega0 = 1.0", "law = \"quaternion_pd\"\nkp = 13.0\nkd = 3.0",
                                "[initial]\nattitude = \"uniform\"\n"));
  cfg.samples = 40;
  int converged = 0;
  for (std::uint64_t i = 0; i < cfg.samples; ++i) {
    const RunRecord r = run_sample(cfg, 0, i);
    converged += r.out.outcome == Outcome::converged;
    CHECK(r.kp == 13.0);
  }
  CHECK(converged == static_cast<int>(cfg.samples));
}

TEST_CASE("eccentric orbit and quaternion_pd: config rules", "[config][eccentric][pd]") {
  CHECK_THROWS_WITH(parse(study("eccentricity = 1.0", "law = \"full_state\"")),
                    Catch::Contains("orbit.eccentricity"));
  CHECK_THROWS_WITH(parse(study("eccentricity = -0.1", "law = \"full_state\"")),
                    Catch::Contains("orbit.eccentricity"));
  CHECK_THROWS_WITH(parse(study("omega0 = 1.0", "law = \"full_state\"\nkp = 3.0")),
                    Catch::Contains("quaternion_pd"));
  const StudyConfig sw =
      parse(study("omega0 = 1.0", "law = \"full_state\"",
                  "[sweep]\nparameter = \"orbit.eccentricity\"\nvalues = [0.0, 0.05, 0.1]\n"));
  REQUIRE(sw.sweep);
  CHECK(config_for_sweep(sw, 2).eccentricity == 0.1);
  // The nominal loop of an eccentric study is analysed as the circular one, and says so.
  const StudyConfig ecc = parse(study("omega0 = 1.0\neccentricity = 0.05", "law = \"full_state\""));
  const RunInput nom = nominal_input(ecc);
  const EquilibriaReport rep = find_equilibria(nom.plant, nom.control);
  CHECK(rep.eccentricity == 0.05);
  CHECK(rep.equilibria.size() == 4);
}
