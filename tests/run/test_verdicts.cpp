// Verdicts on real loops (docs/MODEL.md#outcomes): the window rule's statistics, its
// independence of rate_tol on a well-pointing noisy loop, P(converged) against the spectral
// radius of sampled control, the drifting class of a creeping design, the at-rest classes
// against the rest points of each run's own loop, static equilibria under a periodic torque,
// and forced periodic orbits (Newton shooting, Floquet multipliers, runs on the orbit).
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "model/so3.hpp"
#include "run/forced_orbit.hpp"
#include "run/monitor.hpp"
#include "run/sampled_stability.hpp"
#include "study/sample.hpp"
#include "study/warnings.hpp"

using namespace basin;

namespace {

constexpr double kDeg = kPi / 180.0;

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "inline.toml");
}

// A 50 kg-class LEO smallsat: Θ ≈ diag(2.5, 3.1, 1.9) kg·m² ±10 %, axes misaligned by up to
// 3°, 500 km (ω0 = 0.0011068 rad/s), a 0.05 N·m actuator, 4 Hz control with 30 ms latency, a
// 7.2″ star tracker, gyro noise 5e-5 rad/s and bias, µN·m disturbances, 0.1° tolerance over a
// 600 s window. `control` is the law's [control] lines.
std::string smallsat(const std::string& control, int samples, double t_final,
                     const std::string& extra = "") {
  return "[study]\nname = \"smallsat\"\nsamples = " + std::to_string(samples) +
         "\nseed = 22\n[orbit]\nomega0 = 0.0011068\n[plant]\nmodel = \"rigid\"\n"
         "inertia = [{ dist = \"uniform\", low = 2.25, high = 2.75 },\n"
         "           { dist = \"uniform\", low = 2.79, high = 3.41 },\n"
         "           { dist = \"uniform\", low = 1.71, high = 2.09 }]\n"
         "inertia_misalignment_deg = { dist = \"uniform\", low = 0.0, high = 3.0 }\n"
         "[control]\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nmodel_inertia = \"nominal\"\n"
         "period = 0.25\ndelay = 0.03\n" +
         control +
         "\n[actuator]\ntorque_max = 0.05\n[sensor]\nattitude_noise_deg = 0.002\n"
         "rate_noise = 5e-5\nrate_bias = { dist = \"normal\", mean = 0.0, sigma = 1e-6 }\n"
         "[disturbance]\ntorque_body = { dist = \"normal\", mean = 0.0, sigma = 2e-6 }\n"
         "[initial]\nattitude = \"uniform\"\n"
         "omega_rel = { dist = \"normal\", mean = 0.0, sigma = 0.01 }\n"
         "[integrator]\nmethod = \"dopri5\"\nrtol = 1e-8\natol = 1e-10\nt_final = " +
         std::to_string(t_final) +
         "\n[convergence]\nangle_tol_deg = 0.1\nrate_tol = 5e-5\ndwell = 100\nwindow = 600.0\n" +
         extra;
}
const std::string kPd = "law = \"quaternion_pd\"\nkp = 0.03\nkd = 0.4";
const std::string kSeedHighGain = "law = \"full_state\"\nK = 20000.0\nkd = 0.4";

std::vector<RunRecord> run_all(const StudyConfig& cfg, std::size_t sweep_row = 0) {
  std::vector<RunRecord> out;
  const StudyConfig row = config_for_sweep(cfg, sweep_row);
  for (std::uint64_t i = 0; i < cfg.samples; ++i) out.push_back(run_sample(row, sweep_row, i));
  return out;
}

double fraction_converged(const std::vector<RunRecord>& rs) {
  const auto c = std::count_if(
      rs.begin(), rs.end(), [](const RunRecord& r) { return r.out.outcome == Outcome::converged; });
  return static_cast<double>(c) / static_cast<double>(rs.size());
}

// The smallest geodesic distance from a run's final attitude to a rest point of its own loop
// (the sample's plant, control and perturbations), by the global multi-start search of
// `basin equilibria`: independent of the local Newton solve the monitor uses.
double distance_to_own_rest_point(const StudyConfig& cfg, const RunRecord& r) {
  const RunInput in =
      draw_sample(config_for_sweep(cfg, static_cast<std::size_t>(r.sweep_index)), r.index);
  Plant plant = in.plant;
  plant.eccentricity = 0.0;
  EquilibriaOptions opt;
  opt.starts = 200;
  const EquilibriaReport rep = find_equilibria(plant, in.control, opt, in.perturbations);
  const Vec3 a(r.out.alpha_final), b(r.out.beta_final);
  const Mat3 R = attitude_matrix(a, b, in.control.n, in.control.m);
  double best = kInf;
  for (const Equilibrium& e : rep.equilibria)
    best = std::min(
        best, geodesic_distance(R, attitude_matrix(e.alpha, e.beta, in.control.n, in.control.m)));
  return best;
}

// Every run called spurious_equilibrium or settled_off_target rests within the margin of a rest
// point of its own loop (docs/MODEL.md#outcomes: what the two classes mean).
void check_at_rest_classes(const StudyConfig& cfg, const std::vector<RunRecord>& rs) {
  for (const RunRecord& r : rs) {
    if (r.out.outcome != Outcome::spurious_equilibrium &&
        r.out.outcome != Outcome::settled_off_target)
      continue;
    const double d = distance_to_own_rest_point(cfg, r);
    INFO("run " << r.index << " (" << outcome_name(r.out.outcome) << "): " << d / kDeg
                << " deg from the nearest rest point of its own loop");
    CHECK(d <= cfg.convergence.equilibrium_margin + 1e-9);
  }
}

// Parts (s, c) of an angle e for PointingWindow::add: atan2(s, c) = e.
void add_point(run_detail::PointingWindow& w, double t, double en, double em, double rate) {
  w.add(t, std::sin(en), std::cos(en), std::sin(em), std::cos(em), rate);
}

}  // namespace

TEST_CASE(
    "window statistics: trend, RMS, inside fraction, rate and settling time are exact for "
    "piecewise-linear errors",
    "[run][verdicts]") {
  const double tol = 1e-2;
  // err_n falls linearly from 3 tol at t = 0 through tol at t = 5.5 to 0 at t = 8.25, then rises
  // at 1e-4 per unit time; err_m is constant 0.2 tol; |ω1| is constant 3e-5. 2000 points 0.01
  // apart force the ring buffer to drop points (and the crossing at 5.5 with them).
  run_detail::PointingWindow w(10.0, tol);
  const double slope_up = 1e-4;
  auto en = [&](double t) {
    return t <= 8.25 ? tol * 3.0 * (1.0 - t / 8.25) : slope_up * (t - 8.25);
  };
  for (int k = 0; k <= 2000; ++k) {
    const double t = 0.01 * k;
    add_point(w, t, en(t), 0.2 * tol, 3e-5);
  }
  const run_detail::WindowStats s = w.stats();
  CHECK(s.span == Approx(10.0).epsilon(1e-12));
  // Over [10, 20] err_n is linear: its least-squares trend is the slope times the window.
  CHECK(s.trend_n == Approx(slope_up * 10.0).epsilon(1e-6));
  CHECK(std::abs(s.trend_m) < 1e-12);
  // RMS of a linear function u = slope (t − 8.25) over [10, 20].
  const double a = slope_up * 1.75, b = slope_up * 11.75;
  CHECK(s.rms_n == Approx(std::sqrt((a * a + a * b + b * b) / 3.0)).epsilon(1e-6));
  CHECK(s.rms_m == Approx(0.2 * tol).epsilon(1e-9));
  CHECK(s.rate_rms == Approx(3e-5).epsilon(1e-12));
  // err_n stays below tol over the window (it is 1.175e-3 at the end): all of it is inside.
  CHECK(s.inside_fraction == Approx(1.0).epsilon(1e-12));
  // The last time at or above tol before the window: the crossing at t = 5.5, found among the
  // points the buffer has dropped.
  CHECK(s.t_settle == Approx(5.5).epsilon(1e-9));

  // A window that starts inside an excursion above tol: the run settles where the excursion
  // ends, and the inside fraction is the time below tol.
  run_detail::PointingWindow v(4.0, tol);
  for (int k = 0; k <= 100; ++k) {
    const double t = 0.1 * k;  // err_n: 2 tol until t = 7, then 0.5 tol
    add_point(v, t, t <= 7.0 ? 2.0 * tol : 0.5 * tol, 0.0, 0.0);
  }
  const run_detail::WindowStats q = v.stats();
  CHECK(q.t_settle == Approx(7.0 + 0.1 * (2.0 - 1.0) / (2.0 - 0.5)).epsilon(1e-9));
  // Above tol on [6, 7] and on the part of [7, 7.1] before the crossing.
  CHECK(q.inside_fraction == Approx((10.0 - 7.0 - 0.1 / 1.5) / 4.0).epsilon(1e-9));
}

TEST_CASE(
    "window rule: a well-pointing noisy loop converges whatever rate_tol, and P(converged) "
    "follows the spectral radius of sampled control",
    "[run][verdicts][study]") {
  // The PD law on the smallsat over a control-period sweep. The nominal design's spectral radius
  // is 0.87 at 2 s, 0.53 at 8 s (stable) and 1.14 at 10 s (unstable); its pointing stays within
  // 0.04 deg RMS up to 8 s. Under the old rule (|ω1| < rate_tol at every step of the window)
  // P(converged) was 0 from 2 s on.
  const StudyConfig cfg = parse(smallsat(kPd, 24, 1500.0,
                                         "[sweep]\nparameter = \"control.period\"\n"
                                         "values = [2.0, 8.0, 10.0]\n"));
  const StudyConfig base = sweep_base(cfg);
  for (std::size_t row = 0; row < 3; ++row) {
    const RunInput nom = nominal_input(config_for_sweep(base, cfg.sweep, row));
    const ClosedLoop loop(nom.plant, nom.control, nom.perturbations);
    const double rho = sampled_stability(loop, nom.perturbations.timing()).spectral_radius;
    const std::vector<RunRecord> rs = run_all(cfg, row);
    const double p = fraction_converged(rs);
    INFO("period " << cfg.sweep->values[row] << " s: spectral radius " << rho << ", P(converged) "
                   << p);
    if (rho <= 0.95) {
      CHECK(p >= 0.95);
    } else if (rho > 1.05) {
      CHECK(p < 0.5);
    }
    for (const RunRecord& r : rs) {
      if (r.out.outcome != Outcome::converged) continue;
      // The window rule's settling time: at most the time the pointing quantile allows outside
      // the tolerance into the final window.
      CHECK(r.out.t_settle <=
            r.out.window_start + (1.0 - cfg.convergence.pointing_quantile) * 600.0 + 1e-9);
      CHECK(r.out.t_settle > 0.0);
      CHECK(r.out.err_n_rms_window < cfg.convergence.angle_tol);
    }
  }
  // Halving and doubling rate_tol changes no verdict of a loop that points well (the window
  // rule's converged does not read it).
  const StudyConfig row2 = config_for_sweep(cfg, 0);
  const std::vector<RunRecord> ref = run_all(row2);
  for (const double factor : {0.5, 2.0}) {
    StudyConfig c = row2;
    c.convergence.rate_tol *= factor;
    const std::vector<RunRecord> rs = run_all(c);
    for (std::size_t i = 0; i < rs.size(); ++i) {
      INFO("rate_tol x " << factor << ", run " << i);
      CHECK((rs[i].out.outcome == Outcome::converged) ==
            (ref[i].out.outcome == Outcome::converged));
    }
  }
}

TEST_CASE(
    "a creeping design is drifting, never a spurious equilibrium without one, and validate "
    "warns about its slow mode",
    "[run][verdicts][study]") {
  // Law (1.4) at high gain on the smallsat: the pitch about m is held only by the gravity
  // gradient, a mode with a time constant of about 4e4 s that creeps below rate_tol.
  for (const bool noisy : {true, false}) {
    std::string text = smallsat(kSeedHighGain, 16, 3000.0);
    if (!noisy) {
      // The noise-free loop: the instantaneous rule, each dwell at rest judged for a trend.
      text.replace(text.find("[sensor]"), text.find("[disturbance]") - text.find("[sensor]"), "");
    }
    const StudyConfig cfg = parse(text);
    const std::vector<RunRecord> rs = run_all(cfg);
    std::size_t drifting = 0;
    for (const RunRecord& r : rs) drifting += r.out.outcome == Outcome::drifting ? 1 : 0;
    INFO((noisy ? "noisy" : "noise-free")
         << ": " << drifting << " of " << rs.size() << " drifting");
    CHECK(drifting * 10 >= rs.size() * 8);
    check_at_rest_classes(cfg, rs);
    bool warned = false;
    for (const std::string& w : study_warnings(plan_study(cfg)))
      warned = warned || w.find("slowest linear mode") != std::string::npos;
    CHECK(warned);
  }
}

TEST_CASE("the at-rest classes of the seed's loops rest at an equilibrium of their own loop",
          "[run][verdicts][study]") {
  // Model error and a disturbance: settled_off_target and spurious_equilibrium occur, and each
  // run so classed lies within the margin of a rest point the global search finds.
  const StudyConfig cfg = parse(
      "[study]\nname = \"rest\"\nsamples = 40\nseed = 3\n[plant]\nmodel = \"rigid\"\n"
      "inertia = [{ dist = \"normal\", mean = 4.0, sigma = 0.3 }, 5.0, 6.0]\n"
      "inertia_misalignment_deg = { dist = \"normal\", mean = 0.0, sigma = 2.0 }\n"
      "[control]\nlaw = \"full_state\"\nn = [0.0, 0.6, 0.8]\nm = [0.0, 0.8, -0.6]\n"
      "K_rel = 1.1\nmodel_inertia = \"nominal\"\n[initial]\nattitude = \"uniform\"\n"
      "[integrator]\nmethod = \"rkf78\"\nt_final = 300\n");
  const std::vector<RunRecord> rs = run_all(cfg);
  std::size_t at_rest = 0;
  for (const RunRecord& r : rs)
    at_rest += r.out.outcome == Outcome::spurious_equilibrium ||
                       r.out.outcome == Outcome::settled_off_target
                   ? 1
                   : 0;
  CHECK(at_rest > 0);
  check_at_rest_classes(cfg, rs);
}

TEST_CASE("a periodic torque leaves the static target where it is, a constant one moves it",
          "[run][verdicts]") {
  const std::string head =
      "[study]\nname = \"p\"\nsamples = 4\n[plant]\nmodel = \"rigid\"\ninertia = [4.0, 5.0, 6.0]\n"
      "[control]\nlaw = \"full_state\"\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nK = 13.0\n"
      "[disturbance]\n";
  for (const bool periodic : {true, false}) {
    const StudyConfig cfg =
        parse(head + (periodic ? "torque_periodic = { amplitude = [0.05, 0.2, 0.1], phase_deg = "
                                 "[0.0, 30.0, 60.0] }\n"
                               : "torque_body = [0.05, 0.2, 0.1]\n"));
    const RunInput in = nominal_input(cfg);
    const EquilibriaReport rep = find_equilibria(in.plant, in.control, {}, in.perturbations);
    const auto t = std::find_if(rep.equilibria.begin(), rep.equilibria.end(),
                                [](const Equilibrium& e) { return e.is_target; });
    REQUIRE(t != rep.equilibria.end());
    INFO((periodic ? "periodic" : "constant") << " torque: target moved by " << t->target_distance);
    if (periodic)
      CHECK(t->target_distance < 1e-10);
    else
      CHECK(t->target_distance > 1e-3);
  }
}

TEST_CASE(
    "forced orbits: Newton shooting, Floquet multipliers, the nonlinear libration, and runs "
    "on the orbit",
    "[run][verdicts][eccentric]") {
  auto eccentric = [](double e, const std::string& convergence) {
    return parse(
        "[study]\nname = \"ecc\"\nsamples = 12\nseed = 5\n[orbit]\nomega0 = 1.0\neccentricity = " +
        std::to_string(e) +
        "\n[plant]\nmodel = \"rigid\"\ninertia = [4.0, 5.0, 6.0]\n[control]\n"
        "law = \"full_state\"\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\nK = 13.0\nkd = 1.0\n"
        "[initial]\nattitude = { dist = \"ball\", max_angle_deg = 30 }\n"
        "omega_rel = { dist = \"normal\", mean = 0.0, sigma = 0.01 }\n[integrator]\n"
        "method = \"dopri5\"\nrtol = 1e-10\natol = 1e-12\norbits = 30\n[convergence]\n" +
        convergence);
  };
  const double A = 4.0, B = 5.0, kd = 1.0;
  auto linear = [&](double e) {
    return B * 2.0 * e / std::abs(std::complex<double>(3.0 * A - B, kd));
  };

  SECTION("small e: the multipliers are exp(λ T) of the circular loop, the amplitude linear") {
    const StudyConfig cfg = eccentric(1e-3, "angle_tol_deg = 0.1\n");
    const RunInput nom = nominal_input(cfg);
    const ForcedOrbit o = design_forced_orbit(nom);
    REQUIRE(o.converged);
    CHECK(o.stable);
    CHECK(o.err_n_max == Approx(linear(1e-3)).epsilon(0.01));
    // The circular loop's linearisation at the target: its eigenvalues λ give multipliers
    // exp(λ T), T = 2π, to first order in e.
    Plant circular = nom.plant;
    circular.eccentricity = 0.0;
    const ClosedLoop loop(circular, nom.control);
    const Eigen::Matrix<double, 6, 6> J = linearise(loop, nom.control.n, nom.control.m);
    const Eigen::EigenSolver<Eigen::Matrix<double, 6, 6>> es(J, false);
    std::vector<double> expected, got;
    for (int i = 0; i < 6; ++i)
      expected.push_back(std::abs(std::exp(es.eigenvalues()[i] * kTwoPi)));
    for (const auto& mu : o.multipliers) got.push_back(std::abs(mu));
    std::sort(expected.begin(), expected.end());
    std::sort(got.begin(), got.end());
    for (std::size_t i = 0; i < 6; ++i) CHECK(got[i] == Approx(expected[i]).epsilon(2e-3));
  }

  SECTION("e = 0.05: runs settle on the orbit and match its largest error to 1e-3 deg") {
    const StudyConfig cfg = eccentric(0.05, "angle_tol_deg = 0.1\n");
    const ForcedOrbit o = design_forced_orbit(nominal_input(cfg));
    REQUIRE(o.converged);
    CHECK(o.stable);
    CHECK(o.multiplier_max < 1.0);
    // The linear formula is low by about 8 % here: the libration is nonlinear.
    const double low = o.err_n_max / linear(0.05) - 1.0;
    INFO("orbit " << o.err_n_max / kDeg << " deg, linear " << linear(0.05) / kDeg << " deg");
    CHECK(low > 0.05);
    CHECK(low < 0.12);
    for (const RunRecord& r : run_all(cfg)) {
      INFO("run " << r.index << ": err_n_max_window " << r.out.err_n_max_window / kDeg << " deg");
      CHECK(r.out.outcome == Outcome::settled_on_forced_orbit);
      CHECK(std::abs(r.out.err_n_max_window - o.err_n_max) < 1e-3 * kDeg);
    }
    // A tolerance the orbit fits in: converged.
    const StudyConfig wide = eccentric(0.05, "angle_tol_deg = 5.0\n");
    CHECK(fraction_converged(run_all(wide)) == 1.0);
    // A window shorter than the forcing sees part of the libration; the orbit's largest error
    // (4.4 deg) still decides, and validate warns.
    const StudyConfig short_window = eccentric(0.05, "angle_tol_deg = 4.0\nwindow = 2.0\n");
    CHECK(fraction_converged(run_all(short_window)) == 0.0);
    bool warned = false;
    for (const std::string& w : study_warnings(plan_study(short_window)))
      warned = warned || w.find("shorter than the loop's forcing period") != std::string::npos;
    CHECK(warned);
  }
}
