// Relative equilibria of the closed loop (ω1 = 0, attitude at rest in the orbital frame), their
// Morse indices and the linearised stability of each (docs/MODEL.md#stability-conditions: any
// smooth function on SO(3) has at least four critical points, so other relative equilibria
// always exist).
//
// Attitude convention, used throughout this file. An attitude is R ∈ SO(3) with
//   α = R n,   β = R m,
// so R = I is the target (α = n, β = m); R = [α β α×β][n m n×m]ᵀ recovers R from (α, β).
// Perturbations act on the left in body components: α = exp([δθ]×) α_e, β = exp([δθ]×) β_e.
// Because α' = α×ω1 = −ω1×α, the kinematics in these coordinates are δθ' = −ω1 to first order,
// and the torque balance at rest is J δθ'' = −∇U, with J = Θ*−I the body inertia and ∇U the
// gradient of ClosedLoop::potential with respect to δθ (exact model). Equilibria are therefore
// the critical points of U on SO(3) when Θ̂ = Θ.
//
// Method (find_equilibria). A relative equilibrium is a zero of g(R) = ω1' at the state
// (ω1 = 0, α = R n, β = R m, H = 0), evaluated with ClosedLoop::operator(). For the gyrostat the
// two β×H terms (−ω×H of the plant with ω = ω0β, and +ω0 β×H of law (2.5)) cancel at ω1 = 0,
// so H does not move the equilibria (tests/dynamics/test_equilibria.cpp checks it). g has three
// components and R three degrees of freedom; we solve g = 0 by a damped Newton method on SO(3)
// in exponential coordinates, R ← exp([δ]×) R, with the Jacobian ∂g/∂δ by central differences
// and a backtracking line search on ½|g|² (a steepest-descent step when the Newton step is not
// a descent direction). Starts: the 24 rotations that map the coordinate axes to ± coordinate
// axes, plus `starts` Haar-random rotations (unit quaternions from four normals drawn with
// std::mt19937_64(seed) and our own Box–Muller transform, so the starts are the same on every
// platform). Converged points are merged when their geodesic distance on SO(3) is below
// `dedup_angle`.
//
// Limits. Finitely many starts can miss an equilibrium, in particular one with a small basin
// of attraction for Newton's method. The Morse check is the safety net: on SO(3) the numbers
// c_k of nondegenerate critical points of index k satisfy c_k ≥ b_k = 1 (Z2 Betti numbers
// 1,1,1,1) and Σ(−1)^k c_k = χ(SO(3)) = 0; a failed check means an equilibrium was probably
// missed (or one is degenerate). Degenerate equilibria (a zero Hessian eigenvalue, as at a
// bifurcation value of K) and continua of equilibria are not handled: they are flagged, the
// Morse check then fails on purpose.
//
// Morse index. When the equilibria are critical points of U (EquilibriaReport::potential: an
// exact model Θ̂ = Θ, or Θ̂* = Θ* for the gyrostat, a law that says so, and no perturbation
// that moves the rest points) morse_index is the
// number of negative eigenvalues of the Riemannian Hessian of U at the point, computed by
// second differences of U∘exp in exponential coordinates (at a critical point it is
// coordinate-free). Otherwise there is no potential; morse_index is then the number of
// eigenvalues with negative real part of the 3×3 stiffness S = ∂τ/∂δθ, τ = J g the torque
// balance, i.e. the number of unstable directions of the gradient-like attitude flow
// δθ' = −S δθ. S equals the Hessian of U in the exact case, so both definitions agree there.
// For a general vector field only Σ(−1)^k c_k = 0 is a theorem (Poincaré–Hopf: the parity of
// morse_index is the sign of det S); c_k ≥ 1 is then expected only while Θ̂ is close to Θ.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <complex>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "dynamics/closed_loop.hpp"
#include "model/so3.hpp"

namespace basin {

struct Equilibrium {
  Vec3 alpha = Vec3::UnitZ(), beta = Vec3::UnitY();  // body components
  double U = 0;  // potential part of V (ClosedLoop::potential) at the point [J]
  // Exact model: number of negative eigenvalues of the Hessian of U on SO(3). Otherwise the
  // number of eigenvalues with Re < 0 of the stiffness S = ∂(torque balance)/∂δθ (see above).
  int morse_index = 0;
  // Eigenvalues of the 6×6 linearised closed loop (linearise below): Re > eps, Re < −eps,
  // |Re| ≤ eps with eps = 1e-6 · max|eigenvalue| (the finite-difference Jacobian is accurate
  // to about 1e-9 relative).
  int n_unstable = 0, n_stable = 0, n_neutral = 0;
  std::vector<std::complex<double>> eigenvalues;  // sorted by real part, then imaginary part
  bool is_target = false;  // the target R = I, or its continuation when Θ̂ ≠ Θ (see options)
  double residual = 0;     // |ω1'| at the point [rad/s²]
  // Extensions. Eigenvalues of the Hessian of U (exact model) or the real parts of the
  // eigenvalues of S (otherwise), ascending; degenerate when one of them is ~0, in which case
  // morse_index is not meaningful.
  Vec3 hessian_eigenvalues = Vec3::Zero();
  bool degenerate = false;
  double target_distance = 0;  // geodesic distance on SO(3) from the target [rad]
};

struct EquilibriaOptions {
  int starts = 500;        // Haar-random Newton starts, in addition to the 24 axis rotations
  std::uint64_t seed = 1;  // seed of the random starts
  // Convergence: |g| ≤ tol · s, with s = (4ω0²θ_max + λ)/j_min the scale of ω1' (θ_max the
  // largest plant moment, j_min the smallest moment of J); a few polishing steps follow.
  double tol = 1e-11;
  double dedup_angle = 1e-6;  // [rad] geodesic distance below which two points are one
  // An equilibrium is the target when it is the one nearest to R = I and within this geodesic
  // distance [rad]. With an exact model the target is an equilibrium to rounding (distance ~0,
  // so no other point can be marked); with Θ̂ ≠ Θ it moves, and this marks its continuation.
  // Measured for Θ = diag(4,5,6), K = 13 and a rotated model: the shift is about 1.4 times
  // ‖Θ̂ − Θ‖_F/‖Θ‖_F rad, so 0.25 rad covers model errors up to about 15%.
  double target_angle = 0.25;
};

struct EquilibriaReport {
  std::vector<Equilibrium> equilibria;  // sorted by U
  std::array<int, 4> index_counts{};    // c_0..c_3
  // c_k ≥ 1 for k = 0..3 and Σ(−1)^k c_k = 0, and no degenerate equilibrium.
  bool morse_ok = true;
  std::string morse_message;  // why not, and that an equilibrium was probably missed
  double c_star = std::numeric_limits<double>::infinity();  // min U over non-target equilibria
  bool exact_model = true;                                  // Θ̂ = Θ (to 1e-12 relative)
  // The equilibria are the critical points of U: exact model, a law whose rest points are
  // (dynamics/laws/), and no perturbation that moves them. Morse indices are then U's.
  bool potential = true;
  int newton_converged = 0;  // starts that converged (out of 24 + starts)
  // > 0: the plant's orbit is eccentric, where no relative equilibrium exists (the target is
  // forced into a libration); the report is that of the circular orbit of the same mean motion.
  double eccentricity = 0.0;
};

// All relative equilibria found from the starts above. Pure function of its arguments.
EquilibriaReport find_equilibria(const Plant& plant, const Controller& control,
                                 const EquilibriaOptions& opt = {},
                                 const PerturbationSet& perturbations = {});

// The rest point of `loop` near the attitude R0 (R as in the convention above), the wheel
// momentum held at H: a local damped Newton solve from R0 on the rest condition of
// ClosedLoop::rest_rates, with steps of at most max_distance; nothing when it does not converge
// or ends farther than max_distance [rad] (geodesic) from R0. What the at-rest outcomes of a
// run are decided by (run/, docs/MODEL.md#outcomes). Pure function.
std::optional<Mat3> rest_attitude_near(const ClosedLoop& loop, const Mat3& R0, const Vec3& H,
                                       double max_distance);

// Linearisation of the closed loop at a relative equilibrium (ω1 = 0) in minimal coordinates
// x = (δθ, δω1): state α = exp([δθ]×)α, β = exp([δθ]×)β, ω1 = δω1, H held at `H`. Central
// differences of ClosedLoop::operator(); the (α', β') derivatives are mapped back to δθ' by
// least squares on α' = δθ'×α, β' = δθ'×β, so the upper blocks come out as δθ' = −δω1.
// Rows/columns 0..2 are δθ, 3..5 are δω1.
Eigen::Matrix<double, 6, 6> linearise(const ClosedLoop& loop, const Vec3& alpha, const Vec3& beta,
                                      const Vec3& H = Vec3::Zero());

}  // namespace basin
