// Closed-loop right-hand sides of the seed's control laws (Saakyan 1979) in vector form
// (docs/MODEL.md#physics). Everything here is pure math over a fixed-size state: no heap, no
// I/O, no configuration types. `LoopSystem` is the hot loop of every study; the law and the
// loop kind are template parameters (dynamics/laws.hpp), chosen once per run.
#pragma once

#include <utility>

#include "dynamics/laws.hpp"
#include "dynamics/perturbation.hpp"
#include "dynamics/plant.hpp"
#include "dynamics/state.hpp"

namespace basin {

// The torque M the law commands: for the seed's laws the terms they share,
// −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β, plus the law's own; a law that is not the seed's
// (kSeedTerms false) gives all of its torque itself.
template <class LawT>
[[gnu::always_inline]] inline Vec3 law_torque(const LoopConstants& c, const Vec3& w1, const Vec3& a,
                                              const Vec3& b, const Vec3& H) {
  Vec3 M = Vec3::Zero();
  if constexpr (LawT::kSeedTerms)
    M = -3.0 * c.w0sq * a.cross(c.model_n) + c.w0sq * b.cross(c.model_m) + c.lambda * c.m.cross(b);
  LawT::add_torque(c, M, w1, a, b, H);
  return M;
}

// How the loop of one run is built, fixed at compile time so that the seed's ideal loop pays
// nothing for the extension points: `ideal` (the law's torque, nothing else), `perturbed` (the
// law's torque through the actuator limits, plus external torques), `sampled` (sampled-data
// control: the torque commanded at the last control sample, held, through the same limits).
enum class LoopKind { ideal, perturbed, sampled };

// Writes dx/dt from its parts: ω1', α', β' (= β×ω1), the body's absolute angular acceleration
// ω' for the wheels (H' = −M − I ω', the motors' reaction on them) and ν'.
inline void store_rates(const LoopConstants& c, const Vec3& M, const Vec3& w1_dot,
                        const Vec3& a_dot, const Vec3& b_dot, const Vec3& body_accel, double nu_dot,
                        State& dxdt) {
  for (int i = 0; i < 3; ++i) {
    const auto k = static_cast<std::size_t>(i);
    dxdt[k] = w1_dot[i];
    dxdt[3 + k] = a_dot[i];
    dxdt[6 + k] = b_dot[i];
  }
  if (c.has_wheels) {
    const Vec3 H_dot = -M - c.I.cwiseProduct(body_accel);
    for (int i = 0; i < 3; ++i) dxdt[9 + static_cast<std::size_t>(i)] = H_dot[i];
  } else {
    dxdt[9] = dxdt[10] = dxdt[11] = 0.0;
  }
  dxdt[kNuIndex] = nu_dot;
}

// The external torques of the active perturbations that plant_rhs adds: none, their value at
// (t, x), or their time mean at x (the torque that sets the rest points, ClosedLoop::rest_rates).
enum class External { none, actual, mean };

template <External kExternal>
inline void add_external(const PerturbationSet* perturbations, double t, const State& x,
                         Vec3& torque) {
  if constexpr (kExternal == External::actual) perturbations->add_external_torque(t, x, torque);
  if constexpr (kExternal == External::mean) perturbations->add_mean_external_torque(x, torque);
}

// dx/dt for the applied actuator torque M. The rigid body is the gyrostat with I = 0 and H ≡ 0:
// −ω×Θω expands to the four gyroscopic terms of eq. (1.3). The active perturbations add their
// external torques as kExternal says.
template <External kExternal>
inline void plant_rhs(const LoopConstants& c, const PerturbationSet* perturbations, const State& x,
                      const Vec3& M, State& dxdt, double t) {
  const Vec3 w1 = omega_rel_of(x);
  const Vec3 a = alpha_of(x);
  const Vec3 b = beta_of(x);
  const Vec3 H = wheel_momentum_of(x);
  const Vec3 b_cross_w1 = b.cross(w1);
  if (c.eccentric) {
    // An eccentric orbit (docs/MODEL.md#eccentric-orbit): the orbital frame turns at ν' about
    // β, so ω = ω1 + ν'β and ω' = ω1' + ν'(β×ω1) + ν''β, and 3μ/r³ replaces 3ω0².
    const double nu = x[kNuIndex];
    const double q = 1.0 + c.e * std::cos(nu);
    const double nu_dot = c.ecc_rate * q * q;
    const double nu_ddot = -2.0 * c.e * std::sin(nu) * c.ecc_rate * q * nu_dot;
    const double gg = c.ecc_gg * q * q * q;
    const Vec3 w = w1 + nu_dot * b;
    Vec3 rhs = M - w.cross(c.theta * w + H) + gg * a.cross(c.theta * a);
    add_external<kExternal>(perturbations, t, x, rhs);
    const Vec3 w1_dot = c.J_inv * rhs - nu_dot * b_cross_w1 - nu_ddot * b;
    store_rates(c, M, w1_dot, a.cross(w1), b_cross_w1,
                c.has_wheels ? Vec3(w1_dot + nu_dot * b_cross_w1 + nu_ddot * b) : Vec3::Zero(),
                nu_dot, dxdt);
    return;
  }
  const Vec3 w = w1 + c.w0 * b;  // absolute rate
  // (Θ*−I) ω1' = M − ω0(Θ*−I)(β×ω1) − ω×Θ*ω − ω×H + 3ω0² α×Θ*α   (eqs. 1.3, §2)
  Vec3 rhs = M - w.cross(c.theta * w + H) + 3.0 * c.w0sq * a.cross(c.theta * a);
  add_external<kExternal>(perturbations, t, x, rhs);
  const Vec3 w1_dot = c.J_inv * rhs - c.w0 * b_cross_w1;
  // Circular: the orbit's angle is ν(0) + ω0 t, not integrated (ν' = 0 in the state).
  store_rates(c, M, w1_dot, a.cross(w1), b_cross_w1,
              c.has_wheels ? Vec3(w1_dot + c.w0 * b_cross_w1) : Vec3::Zero(), 0.0, dxdt);
}

// Θ and Θ⁻¹ diagonal (principal body axes): the right-hand sides may use componentwise products.
inline bool principal_axes(const LoopConstants& c) {
  const auto diagonal = [](const Mat3& A) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (i != j && A(i, j) != 0.0) return false;
    return true;
  };
  return diagonal(c.theta) && diagonal(c.J_inv);
}

// The closed loop of one run as an odeint system, with the law and the loop kind fixed at
// compile time.
template <class LawT, LoopKind kKind>
struct LoopSystem {
  const LoopConstants* constants;
  const PerturbationSet* perturbations = nullptr;  // perturbed and sampled loops
  const Vec3* held = nullptr;                      // sampled: the commanded torque on hold

  // The torque the actuators apply at x; `limits` (if given) gets the limits that acted
  // (Perturbation::limit_torque).
  Vec3 applied_torque(const State& x, unsigned* limits = nullptr) const {
    Vec3 M;
    if constexpr (kKind == LoopKind::sampled) {
      M = *held;
    } else {
      M = law_torque<LawT>(*constants, omega_rel_of(x), alpha_of(x), beta_of(x),
                           wheel_momentum_of(x));
    }
    if constexpr (kKind != LoopKind::ideal) {
      const unsigned l = perturbations->limit_torque(x, M);
      if (limits != nullptr) *limits = l;
    } else if (limits != nullptr) {
      *limits = 0;
    }
    return M;
  }
  void operator()(const State& x, State& dxdt, double t) const {
    constexpr External kExternal = kKind == LoopKind::ideal ? External::none : External::actual;
    plant_rhs<kExternal>(*constants, perturbations, x, applied_torque(x), dxdt, t);
  }
};

// The seed's ideal loop (no perturbation) of a rigid plant on a circular orbit, over the
// 9-component RigidState: the hot path of most studies. It computes, operation for operation,
// what LoopSystem<LawT, LoopKind::ideal> computes for such a plant (H = 0, ν' = 0: the
// wheel and eccentric branches of plant_rhs are compiled out), so the two give the same bits.
// With kPrincipal (Θ diagonal, hence Θ⁻¹ diagonal: principal body axes, the common case) the
// three matrix-vector products are componentwise products by the diagonals; the dropped
// off-diagonal terms are exact zeros, so that too changes no result.
template <class LawT, bool kPrincipal>
struct RigidLoopSystem {
  static_assert(!LawT::needs_wheels, "a law that needs wheels has no rigid loop");
  const LoopConstants* constants;
  Vec3 theta_diag = Vec3::Zero(), j_inv_diag = Vec3::Zero();

  explicit RigidLoopSystem(const LoopConstants* c)
      : constants(c), theta_diag(c->theta.diagonal()), j_inv_diag(c->J_inv.diagonal()) {}

  // True when the loop of `c` may use this system: rigid, circular, and (for kPrincipal) Θ and
  // Θ⁻¹ diagonal.
  static bool applies(const LoopConstants& c) {
    if (c.has_wheels || c.eccentric) return false;
    if constexpr (kPrincipal) return principal_axes(c);
    return true;
  }

  // The torque at the full state x (its H is zero): no actuator limit acts on the ideal loop.
  Vec3 applied_torque(const State& x, unsigned* limits = nullptr) const {
    if (limits != nullptr) *limits = 0;
    return law_torque<LawT>(*constants, omega_rel_of(x), alpha_of(x), beta_of(x),
                            wheel_momentum_of(x));
  }

  [[gnu::always_inline]] void operator()(const RigidState& x, RigidState& dxdt,
                                         double /*t*/) const {
    const LoopConstants& c = *constants;
    const Vec3 w1 = omega_rel_of(x);
    const Vec3 a = alpha_of(x);
    const Vec3 b = beta_of(x);
    const Vec3 M = law_torque<LawT>(c, w1, a, b, Vec3::Zero());
    const Vec3 b_cross_w1 = b.cross(w1);
    const Vec3 w = w1 + c.w0 * b;
    Vec3 theta_w, theta_a;
    if constexpr (kPrincipal) {
      theta_w = theta_diag.cwiseProduct(w);
      theta_a = theta_diag.cwiseProduct(a);
    } else {
      theta_w = c.theta * w;
      theta_a = c.theta * a;
    }
    const Vec3 rhs = M - w.cross(theta_w) + 3.0 * c.w0sq * a.cross(theta_a);
    Vec3 w1_dot;
    if constexpr (kPrincipal)
      w1_dot = j_inv_diag.cwiseProduct(rhs) - c.w0 * b_cross_w1;
    else
      w1_dot = c.J_inv * rhs - c.w0 * b_cross_w1;
    const Vec3 a_dot = a.cross(w1);
    for (int i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(i);
      dxdt[k] = w1_dot[i];
      dxdt[3 + k] = a_dot[i];
      dxdt[6 + k] = b_cross_w1[i];
    }
  }
};

// The closed loop with the law chosen at run time: for analysis (equilibria, linearisation,
// tests), where a dispatch per call does not matter. The hot loop uses LoopSystem.
class ClosedLoop {
 public:
  ClosedLoop() : ClosedLoop(Plant{}, Controller{}) {}
  ClosedLoop(const Plant& plant, const Controller& control, PerturbationSet perturbations = {})
      : plant_(plant),
        control_(control),
        c_(plant, control),
        perturbations_(std::move(perturbations)) {}

  const Plant& plant() const { return plant_; }
  const Controller& controller() const { return control_; }
  const LoopConstants& constants() const { return c_; }
  const PerturbationSet& perturbations() const { return perturbations_; }
  const Mat3& body_inertia() const { return c_.J; }  // Θ* − I

  // The torque M the law commands (continuous control, before any actuator limit).
  Vec3 torque(const Vec3& w1, const Vec3& a, const Vec3& b, const Vec3& H) const {
    return with_law(control_.law, [&]<class L>(L) { return law_torque<L>(c_, w1, a, b, H); });
  }

  // dx/dt of the continuous loop: the law's torque through the actuator limits, plus the
  // external torques. (A sampled-data loop has the same rest points; run/ integrates it.)
  void operator()(const State& x, State& dxdt, double t) const {
    with_law(control_.law, [&]<class L>(L) {
      if (perturbations_.empty())
        LoopSystem<L, LoopKind::ideal>{&c_}(x, dxdt, t);
      else
        LoopSystem<L, LoopKind::perturbed>{&c_, &perturbations_}(x, dxdt, t);
    });
  }

  // dx/dt of the loop as it is at rest, for its rest points (the equilibria, the at-rest
  // outcomes): the law's torque at the steady measurement of x (a constant sensor bias, no
  // noise), through the actuator limits, plus the time mean of the external torques (a
  // periodic torque moves no rest point). Without perturbations it is operator() itself.
  void rest_rates(const State& x, State& dxdt) const {
    with_law(control_.law, [&]<class L>(L) {
      if (perturbations_.empty()) {
        LoopSystem<L, LoopKind::ideal>{&c_}(x, dxdt, 0.0);
        return;
      }
      Measurement y;
      y.omega_rel = omega_rel_of(x);
      y.alpha = alpha_of(x);
      y.beta = beta_of(x);
      y.H = wheel_momentum_of(x);
      perturbations_.steady_measurement(y);
      Vec3 M = law_torque<L>(c_, y.omega_rel, y.alpha, y.beta, y.H);
      perturbations_.limit_torque(x, M);
      plant_rhs<External::mean>(c_, &perturbations_, x, M, dxdt, 0.0);
    });
  }

  // Potential part U of the Lyapunov function (plant inertia, exact model):
  //   2U = 3ω0²(α−n)ᵀΘ(α−n) + (β−m)ᵀ(λE − ω0²Θ)(β−m)
  // With Θ* in place of Θ this is also the gyrostat's (seed §2).
  double potential(const Vec3& a, const Vec3& b) const {
    const Vec3 da = a - c_.n;
    const Vec3 db = b - c_.m;
    return 0.5 * (3.0 * c_.w0sq * da.dot(c_.theta * da) - c_.w0sq * db.dot(c_.theta * db) +
                  c_.lambda * db.squaredNorm());
  }

  // V = ½ ω1ᵀ(Θ*−I)ω1 + U.
  double lyapunov(const State& x) const {
    const Vec3 w1 = omega_rel_of(x);
    return 0.5 * w1.dot(c_.J * w1) + potential(alpha_of(x), beta_of(x));
  }

  // The seed's claimed V' (exact model, no perturbation): the law's Lyapunov rate.
  double lyapunov_rate_claimed(const State& x) const {
    const Vec3 w1 = omega_rel_of(x);
    const Vec3 b = beta_of(x);
    return with_law(control_.law, [&]<class L>(L) { return L::lyapunov_rate(c_, w1, b); });
  }

  // True when the controller's model is exact (Θ̂ = Θ).
  bool exact_model() const { return control_.model_inertia == plant_.inertia; }

  // The V-certificate applies: the law has one, the model is exact, and every active
  // perturbation keeps the law's Lyapunov rate.
  bool certificate_applies() const {
    return law_traits(control_.law).certificate && exact_model() && !c_.eccentric &&
           perturbations_.keeps_certificate(control_.law);
  }

  // The relative equilibria are the critical points of U: the law says so for an exact model
  // and every active perturbation keeps it.
  bool potential_applies() const {
    return law_traits(control_.law).potential_equilibria && exact_model() && !c_.eccentric &&
           perturbations_.keeps_potential(control_.law);
  }

  // The coefficients c_a, c_b of the lower bound 2U ≥ c_a|α−n|² + c_b|β−m|², from the
  // extreme eigenvalues of Θ: c_a = 3ω0² θ_min, c_b = λ − ω0² θ_max. c_b > 0 is the seed's
  // condition (1.6) K > max(A, B, C).
  std::pair<double, double> potential_bound_coefficients() const {
    Eigen::SelfAdjointEigenSolver<Mat3> es(c_.theta, Eigen::EigenvaluesOnly);
    const Vec3 ev = es.eigenvalues();
    return {3.0 * c_.w0sq * ev.minCoeff(), c_.lambda - c_.w0sq * ev.maxCoeff()};
  }

 private:
  Plant plant_;
  Controller control_;
  LoopConstants c_;
  PerturbationSet perturbations_;
};

}  // namespace basin
