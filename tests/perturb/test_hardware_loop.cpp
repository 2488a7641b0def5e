// The hardware-in-the-loop perturbations tested as physics: [actuator] limits
// (perturb/actuator.*), sampled-data control with a zero-order hold and delay ([control] period
// and delay, perturb/sampled_control.*, run/run.cpp SampledControl), [sensor] noise and bias
// (perturb/sensor.*), the settled_off_target outcome and the per-run statistics.
//   1. a torque limit is never exceeded (to 1e-12), per axis and in norm, on every accepted
//      step of a run and for random commands; the wheel-momentum limit holds the wheel there;
//   2. period → 0 reproduces the continuous loop, with the error falling like the period
//      (observed order 1 of the zero-order hold);
//   3. the spectral radius of the linearised one-period map predicts stability: runs from
//      near the target converge below the critical period and leave the target above it;
//   4. zero noise reproduces the noise-free sampled run bit for bit; noise is a pure function
//      of (seed, sample, control step);
//   5. the steady RMS pointing error scales linearly with the attitude noise sigma;
//   6. a run resting near the target but outside the tolerance (a disturbance moves its rest
//      point) is settled_off_target, not spurious_equilibrium;
//   7. the config rules: noise needs a period, a delay at most the period, no rate noise for
//      the rate-free law, wheel limits only on a gyrostat; sweeps over perturbation keys.
#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "model/so3.hpp"
#include "perturb/actuator.hpp"
#include "perturb/sampled_control.hpp"
#include "perturb/sensor.hpp"
#include "run/run.hpp"
#include "run/sampled_stability.hpp"
#include "study/sample.hpp"
#include "support/reference_case.hpp"

using namespace basin;
using basin::test::reference_control;
using basin::test::reference_plant;

namespace {

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "inline.toml");
}

// Law (1.4) on the reference plant Θ = diag(4, 5, 6), exact model, K = 13, tumbling starts;
// `extra` adds keys to [control] (first) and further sections.
std::string study(const std::string& control_extra, const std::string& extra, int samples = 20) {
  return R"(
[study]
name = "hardware_inline"
samples = )" +
         std::to_string(samples) +
         R"(
seed = 777

[plant]
inertia = [4.0, 5.0, 6.0]

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
)" + control_extra +
         R"(

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[integrator]
method = "dopri5"
rtol = 1e-9
atol = 1e-12
t_final = 200.0
)" + extra;
}

RunInput input_with(const PerturbationSet& p, const State& x0, double t_final) {
  RunInput in;
  in.plant = reference_plant();
  in.control = reference_control();
  in.perturbations = p;
  in.x0 = x0;
  in.integrator.method = Method::rkf78;
  in.integrator.rtol = 1e-12;
  in.integrator.atol = 1e-14;
  in.integrator.t_final = t_final;
  in.integrator.max_wall_seconds = kInf;
  in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
  return in;
}

PerturbationSet sampled(double period, double delay = 0.0) {
  PerturbationSet s;
  s.items.push_back(std::make_shared<SampledControlTiming>(ControlTiming{period, delay}));
  return s;
}

State tumbling_start() {
  const Mat3 R = axis_angle(Vec3(1.0, 2.0, -0.5).normalized(), 2.0);
  return make_state(Vec3(0.05, -0.1, 0.08), R * Vec3::UnitZ(), R * Vec3::UnitY());
}

double state_distance(const State& a, const State& b) {
  double d = 0.0;
  for (std::size_t i = 0; i < 9; ++i) d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

bool same_outputs(const RunRecord& a, const RunRecord& b) {
  return std::memcmp(&a.out, &b.out, sizeof(RunOutputs)) == 0;
}

}  // namespace

TEST_CASE("actuator limits: the applied torque never exceeds a limit", "[perturb][actuator]") {
  SECTION("random commands through every limit") {
    ActuatorLimits l;
    l.torque_max = 0.7;
    l.torque_max_norm = 1.0;
    const ActuatorLimit lim(l);
    Eigen::Vector3d v;
    std::srand(5);
    int limited = 0;
    for (int k = 0; k < 2000; ++k) {
      Vec3 M = 3.0 * Vec3::Random();
      const Vec3 before = M;
      const unsigned acted = lim.limit_torque(State{}, M);
      CHECK(M.cwiseAbs().maxCoeff() <= 0.7 + 1e-12);
      CHECK(M.norm() <= 1.0 + 1e-12);
      if (acted == 0) CHECK(M == before);
      limited += acted != 0;
    }
    CHECK(limited > 1000);
  }
  SECTION("along runs, continuous and sampled") {
    for (const double period : {0.0, 0.05}) {
      INFO("period " << period);
      PerturbationSet p = sampled(period);
      ActuatorLimits l;
      // Above the largest gravity-gradient torque 3ω0²(C−A)/2 = 3 N*m, so the loop can still
      // turn the body (below it, gravity gradient wins from some attitudes).
      l.torque_max = 5.0;
      p.items.push_back(std::make_shared<ActuatorLimit>(l));
      double peak = 0.0;
      RunInput in = input_with(p, tumbling_start(), 200.0);
      const LoopConstants c(in.plant, in.control);
      const RunResult r = integrate_run(in);
      for (int i = 0; i < 3; ++i) peak = std::max(peak, r.torque_peak[i]);
      CHECK(peak <= 5.0 + 1e-12);
      CHECK(peak == Approx(5.0));  // the limit is reached: the test is not vacuous
      UNSCOPED_INFO("saturated fraction " << r.saturated_fraction << " final error "
                                          << std::max(r.err_n_final, r.err_m_final));
      CHECK(r.saturated_fraction > 0.0);
      CHECK(r.saturated_fraction < 0.5);
      CHECK(std::max(r.err_n_final, r.err_m_final) < 1e-3);
    }
  }
}

TEST_CASE("wheel momentum limit: a saturated wheel absorbs no more", "[perturb][actuator]") {
  const StudyConfig free = parse(R"(
[study]
samples = 8
seed = 5
[plant]
model = "gyrostat"
inertia = [4.0, 5.0, 6.0]
wheel_inertia = [0.1, 0.1, 0.1]
[control]
law = "gyrostat"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K = 13.0
[initial]
attitude = "uniform"
[integrator]
t_final = 150.0
)");
  // Without a limit the wheels need this much momentum; limit them to half of it.
  double need = 0.0;
  std::vector<RunRecord> base;
  for (std::uint64_t i = 0; i < free.samples; ++i) {
    base.push_back(run_sample(free, 0, i));
    for (double h : base.back().out.wheel_momentum_peak) need = std::max(need, h);
  }
  REQUIRE(need > 0.1);
  const double h_max = 0.5 * need;
  StudyConfig limited = free;
  PerturbationParam p;
  p.key = "actuator.wheel_momentum_max";
  p.is_vector = false;
  p.value.comp[0] = Distribution::literal_of(h_max);
  limited.perturbation_params.push_back(p);
  double peak = 0.0, at_limit = 0.0;
  for (std::uint64_t i = 0; i < limited.samples; ++i) {
    const RunRecord r = run_sample(limited, 0, i);
    for (double h : r.out.wheel_momentum_peak) peak = std::max(peak, h);
    at_limit += r.out.momentum_limit_time;
    CHECK(r.perturbation[3] == h_max);  // recorded as set
  }
  CHECK(at_limit > 0.0);
  // The motor stops accelerating at the limit; only the body's own acceleration (−I ω') can
  // push a wheel beyond it, by a little (2% measured here).
  CHECK(peak <= 1.05 * h_max);
  CHECK(peak >= 0.98 * h_max);
}

TEST_CASE("sampled-data control: period → 0 reproduces the continuous loop at order 1",
          "[perturb][sampled]") {
  // A start 30 degrees off the target (a tumbling start is chaotic enough to amplify the
  // hold's error beyond its asymptotic regime).
  const Mat3 R0 = axis_angle(Vec3(1.0, 2.0, -0.5).normalized(), 30.0 * kPi / 180.0);
  const State x0 = make_state(Vec3(0.02, -0.01, 0.03), R0 * Vec3::UnitZ(), R0 * Vec3::UnitY());
  const double horizon = 10.0;
  const RunResult cont = integrate_run(input_with({}, x0, horizon));
  std::vector<double> err;
  const std::vector<double> periods = {0.01, 0.005, 0.0025, 0.00125};
  for (const double T : periods) {
    const RunResult r = integrate_run(input_with(sampled(T), x0, horizon));
    REQUIRE(r.t_end == horizon);
    err.push_back(state_distance(r.x_final, cont.x_final));
  }
  for (std::size_t k = 0; k + 1 < err.size(); ++k) {
    const double order = std::log2(err[k] / err[k + 1]);
    INFO("period " << periods[k] << " error " << err[k] << " next " << err[k + 1] << " order "
                   << order);
    CHECK(order > 0.8);
    CHECK(order < 1.2);
  }
  CHECK(err.back() < 5e-3);
}

TEST_CASE("sampled-data control: the steps end on every sample and switch", "[perturb][sampled]") {
  // With a delay, samples at k·T and switches at k·T + d: every one is a step end, and the
  // first actuation waits for the delay (zero torque before it).
  std::vector<double> times;
  RunInput in = input_with(sampled(0.5, 0.2), tumbling_start(), 5.0);
  integrate_run(in, [&](const ObservedStep& s) { times.push_back(s.t); });
  for (int k = 0; k < 10; ++k) {
    for (const double e : {0.5 * k, 0.5 * k + 0.2}) {
      bool hit = false;
      for (double t : times) hit = hit || t == e;
      INFO("event " << e);
      CHECK(hit);
    }
  }
  // Before the first actuation the only torque is gravity gradient: V changes as without
  // control, so the applied torque there is zero; check through the torque statistics of a
  // run that ends before it.
  RunInput early = input_with(sampled(0.5, 0.2), tumbling_start(), 0.2);
  const RunResult r = integrate_run(early);
  CHECK(r.torque_peak[0] == 0.0);
  CHECK(r.torque_peak[1] == 0.0);
  CHECK(r.torque_peak[2] == 0.0);
}

TEST_CASE("sampled-data control: the spectral radius predicts stability", "[perturb][sampled]") {
  // Θ = diag(4,5,6), K = 13, kd = 1: a lightly damped loop, so the hold destabilises it at a
  // period well below the natural period.
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  for (const double delay_fraction : {0.0, 0.5}) {
    INFO("delay fraction " << delay_fraction);
    const ClosedLoop probe(plant, control, sampled(0.05, 0.05 * delay_fraction));
    const double Tc = critical_period(probe, ControlTiming{0.05, 0.05 * delay_fraction});
    REQUIRE(std::isfinite(Tc));
    CHECK(Tc > 0.01);
    CHECK(Tc < 1.0);
    for (const double factor : {0.8, 1.25}) {
      const double T = factor * Tc;
      const ControlTiming tm{T, delay_fraction * T};
      const ClosedLoop loop(plant, control, sampled(tm.period, tm.delay));
      const double rho = sampled_stability(loop, tm).spectral_radius;
      INFO("T = " << T << " (Tc = " << Tc << "), rho = " << rho);
      CHECK((factor < 1.0 ? rho < 1.0 : rho > 1.0));
      // A start 5 degrees off the target: converges below Tc, leaves the target above.
      const Mat3 R = axis_angle(Vec3(1.0, -1.0, 0.5).normalized(), 5.0 * kPi / 180.0);
      const State x0 = make_state(Vec3::Zero(), R * control.n, R * control.m);
      RunInput in = input_with(sampled(tm.period, tm.delay), x0, 400.0);
      const RunResult r = integrate_run(in);
      const double err = std::max(r.err_n_final, r.err_m_final);
      if (factor < 1.0)
        CHECK(err < 1e-3);
      else
        CHECK(err > 10.0 * kPi / 180.0);
    }
  }
}

TEST_CASE("sensor noise: zero noise is the noise-free run bit for bit, and noise is per step",
          "[perturb][sensor]") {
  const StudyConfig plain = parse(study("period = 0.1\ndelay = 0.02", "", 6));
  const StudyConfig zero = parse(study(
      "period = 0.1\ndelay = 0.02", "[sensor]\nattitude_noise_deg = 0.0\nrate_noise = 0.0\n", 6));
  const StudyConfig noisy = parse(study(
      "period = 0.1\ndelay = 0.02", "[sensor]\nattitude_noise_deg = 0.01\nrate_noise = 1e-4\n", 6));
  for (std::uint64_t i = 0; i < plain.samples; ++i) {
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord b = run_sample(zero, 0, i);
    CHECK(same_outputs(a, b));
    const RunRecord n1 = run_sample(noisy, 0, i);
    const RunRecord n2 = run_sample(noisy, 0, i);
    CHECK(same_outputs(n1, n2));  // reproducible
    CHECK_FALSE(same_outputs(a, n1));
  }
  // The noise of step k depends on (seed, sample, k) only.
  SensorErrors e;
  e.attitude_sigma = 1e-3;
  const SensorNoise s1(e, 1, 2), s2(e, 1, 2), s3(e, 1, 3);
  Measurement y1, y2, y3, y4;
  s1.measure(7, y1);
  s2.measure(7, y2);
  s3.measure(7, y3);
  s1.measure(8, y4);
  CHECK(y1.alpha == y2.alpha);
  CHECK(y1.alpha != y3.alpha);
  CHECK(y1.alpha != y4.alpha);
  // A small rotation: both axes turned alike, still unit and orthogonal.
  CHECK(y1.alpha.norm() == Approx(1.0).epsilon(1e-14));
  CHECK(std::abs(y1.alpha.dot(y1.beta)) < 1e-14);
}

TEST_CASE("sensor noise: the steady RMS pointing error is linear in the attitude sigma",
          "[perturb][sensor]") {
  // Starts at rest on the target; the error is then the loop's response to the noise alone.
  // Averaged over 6 runs of 4 orbits each, the RMS over the last orbit.
  auto rms_for = [](double sigma_deg) {
    const std::string s = study("period = 0.05",
                                "[sensor]\nattitude_noise_deg = " + std::to_string(sigma_deg) +
                                    "\n[convergence]\nearly_stop = false\nangle_tol_deg = 5.0\n",
                                6);
    StudyConfig cfg = parse(s);
    cfg.attitude.kind = AttitudeSpec::Kind::ball;
    cfg.attitude.max_angle = 1e-9;
    for (auto& c : cfg.omega_rel.comp) c = Distribution::literal_of(0.0);
    cfg.integrator.t_final = 4.0 * kTwoPi;
    double sum = 0.0;
    for (std::uint64_t i = 0; i < cfg.samples; ++i) {
      const RunRecord r = run_sample(cfg, 0, i);
      sum += r.out.err_n_rms_window;
    }
    return sum / static_cast<double>(cfg.samples);
  };
  const double r1 = rms_for(0.01), r2 = rms_for(0.02), r4 = rms_for(0.04);
  INFO("rms " << r1 << " " << r2 << " " << r4);
  CHECK(r1 > 0.0);
  // Linear: the same noise draws scaled by sigma drive a (nearly) linear loop.
  CHECK(r2 / r1 == Approx(2.0).epsilon(0.02));
  CHECK(r4 / r1 == Approx(4.0).epsilon(0.04));
}

TEST_CASE("settled_off_target: rest near the target outside the tolerance", "[perturb][outcome]") {
  // A body torque of 0.2 N*m moves the rest point by about |T|/stiffness ~ 1 deg, well outside
  // the 0.1 deg tolerance; the nominal loop's nearest equilibrium is still the target.
  const StudyConfig cfg = parse(study("", "[disturbance]\ntorque_body = [0.2, 0.0, 0.0]\n", 10));
  int off = 0, spurious = 0;
  for (std::uint64_t i = 0; i < cfg.samples; ++i) {
    const RunRecord r = run_sample(cfg, 0, i);
    off += r.out.outcome == Outcome::settled_off_target;
    spurious += r.out.outcome == Outcome::spurious_equilibrium;
    if (r.out.outcome == Outcome::settled_off_target) {
      CHECK(std::max(r.out.err_n_final, r.out.err_m_final) > cfg.convergence.angle_tol);
      CHECK(std::max(r.out.err_n_final, r.out.err_m_final) < 0.2);
      // It rests at the target's continuation in the run's own (disturbed) loop: the rest
      // condition solved by Newton from the target.
      const RunInput in = draw_sample(cfg, i);
      const EquilibriaReport rep = find_equilibria(in.plant, in.control, {}, in.perturbations);
      const Equilibrium* moved = nullptr;
      for (const Equilibrium& e : rep.equilibria)
        if (e.is_target) moved = &e;
      REQUIRE(moved != nullptr);
      const Vec3 a = Eigen::Map<const Vec3>(r.out.alpha_final);
      const Vec3 b = Eigen::Map<const Vec3>(r.out.beta_final);
      const double d =
          geodesic_distance(attitude_matrix(a, b, in.control.n, in.control.m),
                            attitude_matrix(moved->alpha, moved->beta, in.control.n, in.control.m));
      CHECK(d < 1e-3);
      CHECK(moved->target_distance > cfg.convergence.angle_tol);
    }
  }
  CHECK(off > 0);
  // Rests at the other equilibria (e.g. (n, −m)) stay spurious.
  CHECK(off + spurious <= static_cast<int>(cfg.samples));
}

TEST_CASE("hardware config rules", "[perturb][config]") {
  CHECK_THROWS_WITH(parse(study("", "[sensor]\nattitude_noise_deg = 0.01\n")),
                    Catch::Contains("needs sampled-data control"));
  CHECK_THROWS_WITH(parse(study("period = 0.1\ndelay = 0.2", "")),
                    Catch::Contains("must not exceed the period"));
  CHECK_THROWS_WITH(parse(study("delay = 0.2", "")), Catch::Contains("needs sampled-data"));
  CHECK_THROWS_WITH(parse(study("period = -0.1", "")), Catch::Contains("control.period"));
  CHECK_THROWS_WITH(parse(study("", "[actuator]\ntorque_max = 0.0\n")),
                    Catch::Contains("actuator.torque_max"));
  CHECK_THROWS_WITH(parse(study("", "[actuator]\nwheel_momentum_max = 1.0\n")),
                    Catch::Contains("gyrostat"));
  std::string rate_free = study("period = 0.1", "[sensor]\nrate_noise = 1e-4\n");
  rate_free.replace(rate_free.find("\"full_state\""), 12, "\"rate_free\"");
  CHECK_THROWS_WITH(parse(rate_free), Catch::Contains("no rate gyro"));
  // A sweep over a perturbation key switches it on and sets it per row.
  const StudyConfig sw = parse(study(
      "period = 0.1", "[sweep]\nparameter = \"actuator.torque_max\"\nvalues = [0.5, 1.0, 2.0]\n"));
  REQUIRE(sw.sweep);
  CHECK(std::string(sw.sweep->parameter_name()) == "actuator.torque_max");
  const StudyConfig row = config_for_sweep(sw, 2);
  RunRecord rec;
  draw_sample(row, 0, &rec);
  CHECK(rec.perturbation[0] == 2.0);  // [actuator] is first after the (inactive) disturbance
  CHECK_THROWS_WITH(
      parse(study("", "[sweep]\nparameter = \"actuator.torque_max\"\nvalues = [-1.0]\n")),
      Catch::Contains("actuator.torque_max"));
  // One component of a 3-vector parameter: the others keep their values.
  const StudyConfig comp =
      parse(study("",
                  "[disturbance]\ntorque_body = [0.1, 0.0, 0.3]\n[sweep]\n"
                  "parameter = \"disturbance.torque_body.y\"\nvalues = [0.0, 0.2]\n"));
  RunRecord rec2;
  draw_sample(config_for_sweep(comp, 1), 0, &rec2);
  CHECK(rec2.perturbation[0] == 0.1);
  CHECK(rec2.perturbation[1] == 0.2);
  CHECK(rec2.perturbation[2] == 0.3);
  CHECK(std::string(comp.sweep->parameter_name()) == "disturbance.torque_body.y");
}
