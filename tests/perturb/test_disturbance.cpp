// The [disturbance] perturbation (engine/perturb/disturbance.{hpp,cpp}) tested as physics:
//   1. a zero disturbance runs the perturbed right-hand side instantiation and reproduces the
//      unperturbed records bit for bit (same arithmetic);
//   2. its draws come from a stream of its own: no other drawn input of a sample changes;
//   3. the target equilibrium moves to the point where the law's torque, the gravity-gradient
//      and gyroscopic torques and the disturbance balance, by the angle −S⁻¹T of the
//      linearisation (S the Hessian of U at the target), and the report has no potential;
//   4. runs from a nearby start come to rest at that shifted equilibrium;
//   5. the orbital-frame torque is T_x (β×α) + T_y β + T_z α;
//   6. no V-certificate with a disturbance;
//   7. a drawn-disturbance study through the executable: recorded fields with units, replay
//      bit for bit, `basin equilibria` runs.
#include <sys/wait.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dynamics/equilibria.hpp"
#include "io/config_reader.hpp"
#include "io/results_file.hpp"
#include "model/so3.hpp"
#include "perturb/disturbance.hpp"
#include "perturb/registry.hpp"
#include "run/lanes.hpp"
#include "run/run.hpp"
#include "study/sample.hpp"
#include "support/reference_case.hpp"
#include "support/scratch.hpp"
#include "support/test_rng.hpp"

using namespace basin;

namespace {

// A full_state study of law (1.4) drawing from every stream a rigid sample uses. The model is
// the nominal plant while the plant inertia is drawn, so no V-certificate applies with or
// without a disturbance and the two loops may be compared on every output.
// `method`: the bit-for-bit comparisons below use rkf78, which integrates the perturbed and the
// unperturbed loop with the same odeint stepper; with dopri5 or dop853 the unperturbed loop runs
// in the lane kernels (run/lanes.hpp), a different integrator of the same pair.
std::string dispersed_study(const std::string& extra, const std::string& model = "\"nominal\"",
                            bool early_stop = true, const std::string& method = "rkf78") {
  return R"(
[study]
name = "disturbance_inline"
samples = 50
seed = 424242

[orbit]
omega0 = 1.0

[plant]
model = "rigid"
inertia = [{ dist = "normal", mean = 4.0, sigma = 0.3, low = 3.0, high = 5.0 }, 5.0,
           { dist = "uniform", low = 5.5, high = 6.5 }]
inertia_misalignment_deg = { dist = "normal", mean = 0.0, sigma = 2.0 }

[control]
law = "full_state"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
K_rel = { dist = "uniform", low = 1.5, high = 3.0 }
kd = { dist = "lognormal", median = 1.0, sigma_log = 0.3 }
model_inertia = )" +
         model + R"(

[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }

[integrator]
method = ")" +
         method + R"("
rtol = 1e-8
atol = 1e-11
t_final = 150.0

[convergence]
angle_tol_deg = 0.5
rate_tol = 1e-3
dwell = 5.0
early_stop = )" +
         (early_stop ? "true" : "false") + "\n" + extra;
}

StudyConfig parse(const std::string& text) {
  return parse_study_config(text, "inline.toml");
}

using basin::test::reference_control;
using basin::test::reference_plant;

const Vec3 kTorque(1e-2, 2e-2, -1.5e-2);  // [N*m], body frame

PerturbationSet disturbance(const Vec3& body, const Vec3& orbital = Vec3::Zero()) {
  PerturbationSet s;
  s.items.push_back(std::make_shared<DisturbanceTorque>(body, orbital));
  return s;
}

Vec3 rest_acceleration(const ClosedLoop& loop, const Vec3& a, const Vec3& b) {
  State dx{};
  loop(make_state(Vec3::Zero(), a, b), dx, 0.0);
  return Vec3(dx[0], dx[1], dx[2]);
}

// The stored /samples fields (not the perturbation slots) in which two records differ bitwise.
std::vector<std::string> differing_fields(const RunRecord& a, const RunRecord& b) {
  std::vector<std::string> diff;
  for (const SampleField& f : sample_fields()) {
    if (std::string(f.group) != "samples") continue;
    const std::size_t elem = f.mem == SampleField::MemType::i32 ? 4 : 8;
    const auto* pa = reinterpret_cast<const unsigned char*>(&a) + f.offset;
    const auto* pb = reinterpret_cast<const unsigned char*>(&b) + f.offset;
    if (std::memcmp(pa, pb, f.width * elem) != 0) diff.emplace_back(f.name);
  }
  return diff;
}

// The drawn inputs of a record other than the perturbation slots: alpha0 .. wheel_momentum0,
// one contiguous block of doubles.
bool same_drawn_inputs(const RunRecord& a, const RunRecord& b) {
  constexpr std::size_t first = offsetof(RunRecord, alpha0);
  constexpr std::size_t last = offsetof(RunRecord, perturbation);
  return std::memcmp(reinterpret_cast<const unsigned char*>(&a) + first,
                     reinterpret_cast<const unsigned char*>(&b) + first, last - first) == 0;
}

bool same_bits(const State& a, const State& b) {
  return std::memcmp(a.data(), b.data(), sizeof(State)) == 0;
}

int shell(const std::string& cmd) {
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::string quoted(const std::string& s) {
  return "'" + s + "'";
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("a zero disturbance reproduces the unperturbed records bit for bit",
          "[perturb][disturbance]") {
  // Both loops have no V-certificate (inexact model), so every output must agree.
  const StudyConfig plain = parse(dispersed_study(""));
  const StudyConfig zero = parse(dispersed_study("[disturbance]\ntorque_body = [0.0, 0.0, 0.0]\n"));
  // The zero disturbance is active: it takes the perturbed right-hand side.
  REQUIRE(recorded_slots(zero).size() == 4);  // body, orbital, periodic amplitude and phase
  REQUIRE(recorded_slots(plain).empty());
  REQUIRE_FALSE(draw_sample(zero, 0).perturbations.empty());
  REQUIRE(draw_sample(plain, 0).perturbations.empty());

  int outcomes[kOutcomeCount] = {};
  for (std::uint64_t i = 0; i < plain.samples; ++i) {
    INFO("sample " << i);
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord b = run_sample(zero, 0, i);
    CHECK(same_drawn_inputs(a, b));
    CHECK(std::memcmp(&a.out, &b.out, sizeof(RunOutputs)) == 0);
    const auto diff = differing_fields(a, b);
    for (const auto& d : diff) UNSCOPED_INFO("differs: " << d);
    CHECK(diff.empty());
    for (std::size_t k = 0; k < kPerturbationSlots; ++k) CHECK(b.perturbation[k] == 0.0);
    // The final states too (integrate_run, not only what the record keeps).
    const RunResult ra = integrate_run(draw_sample(plain, i));
    const RunResult rb = integrate_run(draw_sample(zero, i));
    CHECK(same_bits(ra.x_final, rb.x_final));
    ++outcomes[static_cast<int>(a.out.outcome)];
  }
  // The comparison covers runs that ended in different ways, not only the easy case.
  for (int k = 0; k < kOutcomeCount; ++k)
    UNSCOPED_INFO(outcome_name(static_cast<Outcome>(k)) << ": " << outcomes[k]);
  CHECK(outcomes[static_cast<int>(Outcome::converged)] > 0);
  CHECK(outcomes[static_cast<int>(Outcome::converged)] < static_cast<int>(plain.samples));

  // And it can fail: a disturbance of 1e-6 N*m changes the outputs of every sample.
  const StudyConfig tiny =
      parse(dispersed_study("[disturbance]\ntorque_body = [1e-6, 0.0, 0.0]\n"));
  for (std::uint64_t i = 0; i < 5; ++i) {
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord c = run_sample(tiny, 0, i);
    CHECK(same_drawn_inputs(a, c));
    CHECK(std::memcmp(&a.out, &c.out, sizeof(RunOutputs)) != 0);
  }
}

TEST_CASE("a zero disturbance agrees with the lane-integrated loop to the integration tolerance",
          "[perturb][disturbance]") {
  // With dopri5 both loops run in the lane kernels, where a zero disturbance adds nothing: the
  // records are the same bit for bit (a nominal model: no certificate either way). Against the
  // same loop through odeint's dopri5 (a perturbation without a lane description keeps its runs
  // on the scalar loop): the same pair and tolerances, not the same operations, so the two agree
  // to the integration error, not bit for bit.
  const StudyConfig plain = parse(dispersed_study("", "\"nominal\"", true, "dopri5"));
  const StudyConfig zero = parse(dispersed_study("[disturbance]\ntorque_body = [0.0, 0.0, 0.0]\n",
                                                 "\"nominal\"", true, "dopri5"));
  REQUIRE(runs_in_lanes(draw_sample(plain, 0)));
  REQUIRE(runs_in_lanes(draw_sample(zero, 0)));
  struct ScalarOnly final : Perturbation {
    const char* name() const override { return "scalar_only"; }
  };
  for (std::uint64_t i = 0; i < plain.samples; ++i) {
    INFO("sample " << i);
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord b = run_sample(zero, 0, i);
    CHECK(same_drawn_inputs(a, b));
    CHECK(std::memcmp(&a.out, &b.out, sizeof(RunOutputs)) == 0);
    RunInput scalar = draw_sample(plain, i);
    scalar.perturbations.items.push_back(std::make_shared<ScalarOnly>());
    REQUIRE_FALSE(runs_in_lanes(scalar));
    const RunResult c = integrate_run(scalar);
    CHECK(a.out.outcome == c.outcome);
    for (int k = 0; k < 3; ++k) {
      CHECK(std::abs(a.out.alpha_final[k] - c.alpha_final[k]) < 1e-4);
      CHECK(std::abs(a.out.beta_final[k] - c.beta_final[k]) < 1e-4);
    }
    CHECK(std::abs(a.out.t_end - c.t_end) < 1.0);
  }
}

TEST_CASE("with an exact model a zero disturbance changes nothing but the certificate",
          "[perturb][disturbance]") {
  // Without early stopping every run goes to the horizon in both loops, along the same
  // trajectory. The unperturbed loop may mark runs `certified` (and so `converged` without a
  // dwell at rest, with a refined t_settle, which costs RHS evaluations); the disturbed one
  // never does. A run the certificate did not decide agrees in every field.
  const StudyConfig plain = parse(dispersed_study("", "\"exact\"", false));
  const StudyConfig zero =
      parse(dispersed_study("[disturbance]\ntorque_body = [0.0, 0.0, 0.0]\n", "\"exact\"", false));
  int certified_plain = 0, decided_by_certificate = 0;
  for (std::uint64_t i = 0; i < plain.samples; ++i) {
    INFO("sample " << i);
    const RunRecord a = run_sample(plain, 0, i);
    const RunRecord b = run_sample(zero, 0, i);
    CHECK(b.out.certified == 0);
    certified_plain += a.out.certified;
    std::vector<std::string> diff = differing_fields(a, b);
    if (a.out.certified == 1) {
      if (a.out.outcome != b.out.outcome) ++decided_by_certificate;
      std::erase_if(diff, [](const std::string& f) {
        return f == "certified" || f == "outcome" || f == "t_settle" || f == "n_rhs";
      });
    }
    for (const auto& d : diff) UNSCOPED_INFO("differs: " << d);
    CHECK(diff.empty());
    CHECK(std::memcmp(a.out.alpha_final, b.out.alpha_final, sizeof a.out.alpha_final) == 0);
    CHECK(a.out.V_final == b.out.V_final);
  }
  INFO(certified_plain << " certified without the disturbance, " << decided_by_certificate
                       << " of them classified differently with it");
  CHECK(certified_plain > 0);
}

TEST_CASE("a drawn disturbance does not change any other drawn input", "[perturb][disturbance]") {
  const std::string drawn =
      "[disturbance]\n"
      "torque_body = [{ dist = \"normal\", mean = 0.0, sigma = 0.01 },\n"
      "               { dist = \"uniform\", low = -0.02, high = 0.02 }, 0.003]\n"
      "torque_orbital = { dist = \"normal\", mean = 0.0, sigma = 0.005 }\n";
  const StudyConfig plain = parse(dispersed_study(""));
  const StudyConfig with = parse(dispersed_study(drawn));
  // The same disturbance in a study that draws its other inputs differently.
  std::string other_text = dispersed_study(drawn);
  other_text.replace(other_text.find("attitude = \"uniform\""), 20,
                     "attitude = { dist = \"ball\", max_angle_deg = 30 }");
  const StudyConfig other = parse(other_text);
  const std::vector<RecordedSlot> slots = recorded_slots(with);
  REQUIRE(slots.size() == 4);
  CHECK(std::string(slots[0].field.name) == "disturbance_torque_body");
  CHECK(std::string(slots[1].field.name) == "disturbance_torque_orbital");
  CHECK(slots[1].offset == 3);
  CHECK(std::string(slots[2].field.name) == "disturbance_torque_periodic_amplitude");
  CHECK(slots[3].offset == 9);

  double first_body0 = 0.0;
  bool body0_varies = false;
  for (std::uint64_t i = 0; i < 200; ++i) {
    INFO("sample " << i);
    RunRecord ra, rb, rc;
    const RunInput a = draw_sample(plain, i, &ra);
    const RunInput b = draw_sample(with, i, &rb);
    const RunInput c = draw_sample(other, i, &rc);
    // Every other drawn input: α0, β0, ω1(0), Θ, Θ̂, K, kd (and the wheels, zero here).
    CHECK(same_drawn_inputs(ra, rb));
    CHECK(same_bits(a.x0, b.x0));
    CHECK(a.plant.inertia == b.plant.inertia);
    CHECK(a.control.model_inertia == b.control.model_inertia);
    CHECK(a.control.lambda == b.control.lambda);
    CHECK(a.control.kd == b.control.kd);
    // The disturbance's own draws do not depend on how the other inputs are drawn either.
    for (std::size_t k = 0; k < 6; ++k) CHECK(rb.perturbation[k] == rc.perturbation[k]);
    CHECK_FALSE(same_bits(b.x0, c.x0));
    // What is recorded is what acts.
    REQUIRE(b.perturbations.items.size() == 1);
    const auto* d = dynamic_cast<const DisturbanceTorque*>(b.perturbations.items[0].get());
    REQUIRE(d != nullptr);
    for (int k = 0; k < 3; ++k) {
      CHECK(d->body()[k] == rb.perturbation[k]);
      CHECK(d->orbital()[k] == rb.perturbation[3 + k]);
    }
    CHECK(rb.perturbation[2] == 0.003);  // the literal component
    if (i == 0)
      first_body0 = rb.perturbation[0];
    else
      body0_varies = body0_varies || rb.perturbation[0] != first_body0;
    for (std::size_t k = 6; k < kPerturbationSlots; ++k) CHECK(rb.perturbation[k] == 0.0);
  }
  CHECK(body0_varies);
}

TEST_CASE("a body-frame disturbance moves the target to where the torques balance",
          "[perturb][disturbance][equilibria]") {
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  const PerturbationSet dist = disturbance(kTorque);
  const ClosedLoop loop(plant, control, dist);
  const ClosedLoop ideal(plant, control);

  const EquilibriaReport r0 = find_equilibria(plant, control);
  const EquilibriaReport r = find_equilibria(plant, control, {}, dist);
  CHECK(r0.potential);
  CHECK_FALSE(r.potential);
  CHECK(r.exact_model);
  INFO(r.morse_message);
  CHECK(r.equilibria.size() == 4);  // a small torque keeps the four classical equilibria
  CHECK(r.morse_ok);

  const Equilibrium* target = nullptr;
  for (const Equilibrium& e : r.equilibria)
    if (e.is_target) target = &e;
  REQUIRE(target != nullptr);
  for (const Equilibrium& e : r.equilibria)
    CHECK(e.target_distance >= target->target_distance);  // the nearest to R = I
  const Vec3 a = target->alpha, b = target->beta;

  // Rest: the full right-hand side gives ω1' ≈ 0 there (the solver's tolerance is
  // 1e-11 · (4ω0²θmax + λ)/θmin ≈ 9e-11 rad/s²; measured 3e-19) ...
  const double residual = rest_acceleration(loop, a, b).norm();
  INFO("residual |omega_rel'| at the shifted target = " << residual);
  CHECK(residual < 1e-10);
  // ... while neither the target itself nor the shifted point without the torque is at rest:
  // there |ω1'| = |Θ⁻¹T| ≈ 4.6e-3.
  const double j_inv_T = (plant.inertia.inverse() * kTorque).norm();
  CHECK(rest_acceleration(loop, control.n, control.m).norm() == Approx(j_inv_T).epsilon(1e-12));
  CHECK(rest_acceleration(ideal, a, b).norm() == Approx(j_inv_T).epsilon(1e-9));

  // The balance, term by term: law torque + gravity gradient + gyroscopic + disturbance = 0.
  const double w0 = plant.omega0;
  const Mat3& Th = plant.inertia;
  const Vec3 M = loop.torque(Vec3::Zero(), a, b, Vec3::Zero());
  const Vec3 gravity = 3.0 * w0 * w0 * a.cross(Th * a);
  const Vec3 gyro = -(w0 * b).cross(Th * (w0 * b));  // −ω×Θω with ω = ω0β at rest
  const Vec3 balance = M + gravity + gyro + kTorque;
  INFO("M = " << M.transpose() << ", gravity = " << gravity.transpose()
              << ", gyroscopic = " << gyro.transpose());
  INFO("|M + gravity + gyroscopic + T| = " << balance.norm());
  CHECK(balance.norm() < 1e-14);
  CHECK(M.norm() > 0.5 * kTorque.norm());  // the law really works against the torque

  // The shift. With α = exp([δ]×)n, β = exp([δ]×)m the torque balance at rest is
  // ∇U(δ) + T = 0, and U's Hessian at the target is, for Θ = diag(A, B, C), n = e3, m = e2,
  //   S = diag(3B + λ − C, 3A, λ − A) = diag(22, 12, 9)   (ω0 = 1, λ = 13),
  // so δ ≈ −S⁻¹T = (−4.545e-4, −1.667e-3, 1.667e-3), |δ| ≈ 2.400e-3 rad. The error of the
  // linearisation is O(|δ|²) against O(|δ|), i.e. of relative order |δ| ≈ 0.24 %; we allow 0.5 %
  // (measured: |δ| = 2.40081e-3 rad, |δ − δ_lin| = 8.5e-7, 0.035 %).
  const Vec3 S(3.0 * 5.0 + 13.0 - 6.0, 3.0 * 4.0, 13.0 - 4.0);
  const Vec3 delta_lin = -(kTorque.array() / S.array()).matrix();
  const Mat3 R = attitude_matrix(a, b, control.n, control.m);
  const Vec3 delta = rotation_log(R);
  INFO("shift delta = " << delta.transpose() << " (|delta| = " << delta.norm()
                        << " rad), linearised " << delta_lin.transpose()
                        << " (|.| = " << delta_lin.norm() << ")");
  CHECK(delta_lin.norm() == Approx(2.400e-3).epsilon(1e-3));
  CHECK((delta - delta_lin).norm() < 5e-3 * delta_lin.norm());
  CHECK(target->target_distance == Approx(delta.norm()).epsilon(1e-9));
  CHECK(target->target_distance == Approx(delta_lin.norm()).epsilon(5e-3));
  // S from the engine's own Hessian of U (second differences) agrees with the formula.
  {
    const double h = 1e-4;
    auto U = [&](const Vec3& d) {
      const Mat3 Rd = rotation_exp(d);
      return ideal.potential(Rd * control.n, Rd * control.m);
    };
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = h * Vec3::Unit(i);
      const double hii = (U(e) - 2.0 * U(Vec3::Zero()) + U(-e)) / (h * h);
      CHECK(hii == Approx(S[i]).epsilon(1e-6));
    }
  }
  // The shifted target is still asymptotically stable: stiffness positive, six stable modes.
  CHECK(target->morse_index == 0);
  CHECK(target->n_stable == 6);
  CHECK(target->hessian_eigenvalues.minCoeff() > 0.0);
}

TEST_CASE("runs from a nearby start come to rest at the shifted equilibrium",
          "[perturb][disturbance][run]") {
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  const PerturbationSet dist = disturbance(kTorque);
  const EquilibriaReport rep = find_equilibria(plant, control, {}, dist);
  const Equilibrium* target = nullptr;
  for (const Equilibrium& e : rep.equilibria)
    if (e.is_target) target = &e;
  REQUIRE(target != nullptr);
  const Mat3 R_eq = attitude_matrix(target->alpha, target->beta, control.n, control.m);

  RunInput in;
  in.plant = plant;
  in.control = control;
  in.perturbations = dist;
  in.integrator.method = Method::dopri5;
  in.integrator.rtol = 1e-11;
  in.integrator.atol = 1e-14;
  in.integrator.t_final = 1000.0;
  // The rest point is ~0.1 deg off the target on err_n and err_m: a 1 deg tolerance, and a
  // rest tolerance tight enough that "at rest" means within ~1e-8 rad of the rest point.
  in.convergence.angle_tol = 1.0 * kPi / 180.0;
  in.convergence.rate_tol = 1e-8;
  in.convergence.dwell = 20.0;

  const Vec3 axes[3] = {Vec3(1.0, 1.0, 1.0).normalized(), Vec3(-1.0, 0.5, 0.2).normalized(),
                        Vec3(0.0, 0.0, 1.0)};
  for (const Vec3& axis : axes) {
    INFO("start 10 deg about " << axis.transpose());
    const Mat3 R0 = axis_angle(axis, 10.0 * kPi / 180.0);
    in.x0 = make_state(Vec3::Zero(), R0 * control.n, R0 * control.m);
    const RunResult r = integrate_run(in);
    CHECK(r.outcome == Outcome::converged);
    CHECK(r.certified == 0);
    const Vec3 af(r.alpha_final), bf(r.beta_final);
    const Mat3 Rf = attitude_matrix(af, bf, control.n, control.m);
    const double dist_eq = geodesic_distance(Rf, R_eq);
    const double dist_target = geodesic_distance(Rf, Mat3::Identity());
    INFO("t_end " << r.t_end << ", |omega_rel| " << Vec3(r.omega_rel_final).norm()
                  << ", distance to the shifted equilibrium " << dist_eq << " rad, to the target "
                  << dist_target << " rad");
    CHECK(dist_eq < 1e-6);  // measured 1e-9 .. 2e-9 rad
    CHECK(dist_target == Approx(target->target_distance).epsilon(1e-3));
    CHECK(r.t_end < in.integrator.t_final);  // stopped on dwell, not at the horizon
  }
}

TEST_CASE("the orbital-frame torque is T_x (beta x alpha) + T_y beta + T_z alpha",
          "[perturb][disturbance]") {
  const Vec3 n = Vec3::UnitZ(), m = Vec3::UnitY();
  const double T = 0.037;
  // At the target α = n, β = m a torque about the orbit normal is T m in the body.
  {
    const DisturbanceTorque d(Vec3::Zero(), Vec3(0.0, T, 0.0));
    Vec3 torque = Vec3::Zero();
    d.add_external_torque(0.0, make_state(Vec3::Zero(), n, m), torque);
    CHECK(torque == T * m);
  }
  // The same through a study config ([disturbance] torque_orbital, nominal_perturbations).
  {
    const StudyConfig cfg =
        parse(dispersed_study("[disturbance]\ntorque_orbital = [0.0, 0.037, 0.0]\n"));
    const PerturbationSet set = nominal_perturbations(cfg);
    REQUIRE(set.items.size() == 1);
    Vec3 torque = Vec3::Zero();
    set.add_external_torque(0.0, make_state(Vec3::Zero(), n, m), torque);
    CHECK(torque == T * m);
  }
  // At random attitudes: each orbital component maps to its orbital axis in body components,
  // x (orbital velocity) = β×α, y (orbit normal) = β, z (radius) = α, a right-handed
  // orthonormal frame, and the body torque does not depend on the attitude.
  test::TestRng rng(2025);
  const Vec3 body(0.01, -0.02, 0.005);
  for (int trial = 0; trial < 50; ++trial) {
    INFO("trial " << trial);
    const Mat3 R = rng.rotation();
    const Vec3 a = R * n, b = R * m;
    const Vec3 w1 = rng.normal3(0.3);  // the torque does not depend on the rate either
    const State x = make_state(w1, a, b);
    const double t = rng.uniform(0.0, 100.0);
    const Vec3 axis[3] = {b.cross(a), b, a};
    Mat3 F;
    for (int k = 0; k < 3; ++k) F.col(k) = axis[k];
    CHECK((F.transpose() * F - Mat3::Identity()).norm() < 1e-14);
    CHECK(F.determinant() == Approx(1.0).epsilon(1e-14));
    for (int k = 0; k < 3; ++k) {
      const DisturbanceTorque d(Vec3::Zero(), T * Vec3::Unit(k));
      Vec3 torque = Vec3::Zero();
      d.add_external_torque(t, x, torque);
      CHECK((torque - T * axis[k]).norm() < 1e-15);
    }
    // A general torque: its orbital components come back by projection on the frame, and a
    // body torque is added as it is, on top of what is already there.
    const Vec3 To = rng.normal3(0.01);
    const DisturbanceTorque d(body, To);
    const Vec3 before = rng.normal3(1.0);
    Vec3 torque = before;
    d.add_external_torque(t, x, torque);
    const Vec3 orbital_part = torque - before - body;
    CHECK((F.transpose() * orbital_part - To).norm() < 1e-15);
    CHECK(orbital_part.norm() == Approx(To.norm()).epsilon(1e-13));
    const DisturbanceTorque body_only(body, Vec3::Zero());
    Vec3 tb = Vec3::Zero();
    body_only.add_external_torque(t, x, tb);
    CHECK(tb == body);
  }
}

TEST_CASE("no V-certificate with a disturbance", "[perturb][disturbance][certificate]") {
  const Plant plant = reference_plant();
  const Controller control = reference_control();
  const ConvergenceOptions conv;
  const ClosedLoop ideal(plant, control);
  const ClosedLoop zero(plant, control, disturbance(Vec3::Zero()));
  const ClosedLoop pushed(plant, control, disturbance(kTorque, Vec3(0.0, 0.01, 0.0)));
  // c = ½ min(3ω0²θmin, λ − ω0²θmax) (2 sin(tol/2))², halved: ¼ · 7 · (2 sin(0.05°))².
  const double s = 2.0 * std::sin(0.5 * conv.angle_tol);
  CHECK(certificate_level(ideal, conv) == Approx(0.25 * 7.0 * s * s).epsilon(1e-12));
  CHECK(certificate_level(ideal, conv) > 0.0);
  CHECK(certificate_level(zero, conv) == 0.0);
  CHECK(certificate_level(pushed, conv) == 0.0);
  CHECK_FALSE(zero.certificate_applies());
  CHECK_FALSE(pushed.certificate_applies());
  CHECK_FALSE(zero.potential_applies());

  // A run that starts at the target at rest is certified at t = 0 without a disturbance, and
  // not with one, even a zero one; with a real one it comes to rest by dwell, uncertified.
  RunInput in;
  in.plant = plant;
  in.control = control;
  in.integrator.t_final = 200.0;
  in.convergence.angle_tol = 1.0 * kPi / 180.0;
  in.x0 = make_state(Vec3::Zero(), control.n, control.m);
  const RunResult r_ideal = integrate_run(in);
  CHECK(r_ideal.outcome == Outcome::converged);
  CHECK(r_ideal.certified == 1);
  CHECK(r_ideal.t_end == 0.0);
  for (const PerturbationSet& p : {disturbance(Vec3::Zero()), disturbance(kTorque)}) {
    in.perturbations = p;
    const RunResult r = integrate_run(in);
    CHECK(r.outcome == Outcome::converged);
    CHECK(r.certified == 0);
    CHECK(r.t_end >= in.convergence.dwell);
  }
}

TEST_CASE("basin run, replay and equilibria on a study with a drawn disturbance",
          "[perturb][disturbance][cli]") {
  const test::Scratch tmp("basin_disturbance");
  const std::string study = std::string(BASIN_TEST_DATA) + "/studies/disturbance.toml";
  const std::string file = tmp.file("disturbance.h5");
  const std::string err = tmp.file("err.txt");
  REQUIRE(shell(quoted(BASIN_EXE) + " run " + quoted(study) + " -o " + quoted(file) +
                " --threads 2 --quiet >/dev/null 2>" + quoted(err)) == 0);

  const ResultsReader r(file);
  REQUIRE(r.complete());
  const StudyConfig cfg = parse_study_config(r.attr_string("/", "config"), "stored config");
  const std::uint64_t n = r.n_rows();
  REQUIRE(n == cfg.samples);
  for (const char* name : {"disturbance_torque_body", "disturbance_torque_orbital"}) {
    INFO(name);
    const std::string ds = std::string("/samples/") + name;
    REQUIRE(r.exists(ds));
    CHECK(r.shape(ds) == std::vector<std::size_t>{n, 3});
    CHECK(r.attr_string(ds, "units") == "N*m");
  }
  // The stored draws are the sample's draws, and they are not all equal.
  const std::vector<SampleField> pf = perturbation_fields(cfg);
  const auto body = r.read_f64("/samples/disturbance_torque_body");
  const auto orbital = r.read_f64("/samples/disturbance_torque_orbital");
  const auto certified = r.read_i64("/samples/certified");
  const auto outcome = r.read_i64("/samples/outcome");
  int converged = 0;
  for (std::uint64_t row = 0; row < n; ++row) {
    INFO("row " << row);
    RunRecord drawn;
    draw_sample(cfg, r.read_record(row).index, &drawn);
    for (std::size_t k = 0; k < 3; ++k) {
      CHECK(body[3 * row + k] == drawn.perturbation[k]);
      CHECK(orbital[3 * row + k] == drawn.perturbation[3 + k]);
    }
    CHECK(orbital[3 * row] == 0.0);
    CHECK(orbital[3 * row + 2] == 0.0);
    CHECK(certified[row] == 0);  // never certified with a disturbance
    converged += outcome[row] == 0 ? 1 : 0;
  }
  CHECK(body[0] != body[3]);
  CHECK(converged > static_cast<int>(n) / 2);

  // Every row re-run in process reproduces its record bit for bit, perturbation slots included.
  for (std::uint64_t row = 0; row < n; ++row) {
    const RunRecord stored = r.read_record(row, pf);
    const RunRecord again = run_sample(cfg, 0, stored.index);
    INFO("row " << row);
    CHECK(differing_fields(stored, again).empty());
    CHECK(std::memcmp(stored.perturbation, again.perturbation, sizeof(stored.perturbation)) == 0);
  }
  // Through the executable, for a handful of rows.
  for (const std::uint64_t row :
       {std::uint64_t{0}, std::uint64_t{1}, std::uint64_t{37}, std::uint64_t{64}, n - 1}) {
    INFO("replay row " << row);
    const int rc = shell(quoted(BASIN_EXE) + " replay " + quoted(file) + " " + std::to_string(row) +
                         " >/dev/null 2>" + quoted(err));
    INFO("stderr: " << slurp(err));
    CHECK(rc == 0);
  }

  const std::string out = tmp.file("eq.txt");
  const int rc = shell(quoted(BASIN_EXE) + " equilibria " + quoted(study) + " >" + quoted(out) +
                       " 2>" + quoted(err));
  INFO("stdout: " << slurp(out) << "\nstderr: " << slurp(err));
  CHECK(rc == 0);
  CHECK(slurp(out).find("yes") != std::string::npos);  // a target was found
}
