// Relative equilibria of the closed loop: multi-start Newton on SO(3), Morse indices and
// linearised stability. The method and its limits are documented in equilibria.hpp.
#include "dynamics/equilibria.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <random>
#include <sstream>

#include "model/random_bits.hpp"

namespace basin {

namespace {

// Re-orthonormalises a rotation matrix that has accumulated rounding drift from many products
// (Gram–Schmidt on the columns keeps it within a few ulps of SO(3)).
Mat3 orthonormalise(const Mat3& R) {
  Mat3 Q;
  Vec3 c0 = R.col(0).normalized();
  Vec3 c1 = R.col(1) - c0.dot(R.col(1)) * c0;
  c1.normalize();
  Q.col(0) = c0;
  Q.col(1) = c1;
  Q.col(2) = c0.cross(c1);
  return Q;
}

// A Haar-random rotation: a unit quaternion from four independent standard normals, drawn by
// the shared Box–Muller transform of model/random_bits.hpp so that the starts do not depend on
// the standard library.
Mat3 random_rotation(std::mt19937_64& gen) {
  Eigen::Vector4d q;
  for (int k = 0; k < 4; k += 2) {
    const double u_open = open_unit_interval(gen());
    const auto [z0, z1] = box_muller(u_open, unit_interval(gen()));
    q[k] = z0;
    q[k + 1] = z1;
  }
  return rotation_from_quaternion(q);
}

// The 24 rotations that map the coordinate axes to ± coordinate axes (signed permutation
// matrices of determinant +1). For a principal-axis target they contain every equilibrium of
// the classical problem, so those are found from an exact start.
std::vector<Mat3> axis_rotations() {
  std::vector<Mat3> out;
  std::array<int, 3> p{0, 1, 2};
  do {
    for (int signs = 0; signs < 8; ++signs) {
      Mat3 M = Mat3::Zero();
      for (int i = 0; i < 3; ++i)
        M(p[static_cast<std::size_t>(i)], i) = (signs >> i & 1) ? -1.0 : 1.0;
      if (M.determinant() > 0.0) out.push_back(M);
    }
  } while (std::next_permutation(p.begin(), p.end()));
  return out;
}

// The residual g(R) = ω1' at rest (ω1 = 0, the wheel momentum held at H) of the loop as it is
// at rest (ClosedLoop::rest_rates: mean external torques, steady measurement), and the tools
// Newton needs.
class RestResidual {
 public:
  explicit RestResidual(const ClosedLoop& loop, const Vec3& H = Vec3::Zero())
      : loop_(loop), n_(loop.controller().n), m_(loop.controller().m), H_(H) {}

  Vec3 operator()(const Mat3& R) const {
    const State x = make_state(Vec3::Zero(), R * n_, R * m_, H_);
    State dx{};
    loop_.rest_rates(x, dx);
    return Vec3(dx[0], dx[1], dx[2]);
  }

  // ∂g(exp([δ]×)R)/∂δ at δ = 0 by central differences.
  Mat3 jacobian(const Mat3& R, double h = 1e-6) const {
    Mat3 D;
    for (int j = 0; j < 3; ++j) {
      const Vec3 e = h * Vec3::Unit(j);
      D.col(j) = ((*this)(rotation_exp(e) * R) - (*this)(rotation_exp(-e) * R)) / (2.0 * h);
    }
    return D;
  }

 private:
  const ClosedLoop& loop_;
  Vec3 n_, m_, H_;
};

// The scale of ω1' that makes the Newton tolerance relative (EquilibriaOptions::tol):
// (4ω0²θ_max + |λ|)/j_min, θ_max the largest plant moment, j_min the smallest moment of J.
double residual_scale(const ClosedLoop& loop) {
  const Eigen::SelfAdjointEigenSolver<Mat3> es_theta(loop.plant().inertia, Eigen::EigenvaluesOnly);
  const Eigen::SelfAdjointEigenSolver<Mat3> es_j(loop.body_inertia(), Eigen::EigenvaluesOnly);
  const double w0sq = loop.plant().omega0 * loop.plant().omega0;
  return (4.0 * w0sq * es_theta.eigenvalues().maxCoeff() + std::abs(loop.controller().lambda)) /
         es_j.eigenvalues().minCoeff();
}

struct NewtonResult {
  Mat3 R;
  double residual = 0.0;
  bool converged = false;
};

// Damped Newton on SO(3) for g(R) = 0 with a backtracking (Armijo) line search on ½|g|²;
// kMaxStep [rad] caps one step.
NewtonResult newton(const RestResidual& g, Mat3 R, double tol_abs, double kMaxStep = 1.0) {
  constexpr int kMaxIterations = 200;
  constexpr int kPolishSteps = 3;
  Vec3 gR = g(R);
  double phi = 0.5 * gR.squaredNorm();
  int polish = 0;
  bool converged = false;
  for (int it = 0; it < kMaxIterations; ++it) {
    if (std::sqrt(2.0 * phi) <= tol_abs) {
      converged = true;
      // Once within tolerance, a few more Newton steps take the residual to rounding level.
      if (++polish > kPolishSteps) break;
    }
    const Mat3 D = g.jacobian(R);
    const Vec3 grad = D.transpose() * gR;  // ∇(½|g|²) in exponential coordinates
    Vec3 dir;
    const Eigen::FullPivLU<Mat3> lu(D);
    if (lu.isInvertible()) {
      dir = -lu.solve(gR);
    } else {
      dir = -grad;
    }
    // A Newton step from an ill-conditioned Jacobian can point uphill; fall back to steepest
    // descent then, so that the merit function always decreases.
    if (!dir.allFinite() || grad.dot(dir) >= 0.0) dir = -grad;
    const double step = dir.norm();
    if (!(step > 0.0)) break;
    if (step > kMaxStep) dir *= kMaxStep / step;
    const double slope = grad.dot(dir);
    double t = 1.0;
    bool accepted = false;
    while (t > 1e-12) {
      const Mat3 Rt = orthonormalise(rotation_exp(t * dir) * R);
      const Vec3 gt = g(Rt);
      const double phit = 0.5 * gt.squaredNorm();
      if (phit <= phi + 1e-4 * t * slope || (converged && phit < phi)) {
        R = Rt;
        gR = gt;
        phi = phit;
        accepted = true;
        break;
      }
      t *= 0.5;
    }
    if (!accepted) break;  // no further decrease: a local minimum of |g| or rounding level
  }
  return {R, std::sqrt(2.0 * phi), converged || std::sqrt(2.0 * phi) <= tol_abs};
}

// Hessian of f(δ) = U(exp([δ]×)α, exp([δ]×)β) at δ = 0 by second differences, symmetrised.
Mat3 potential_hessian(const ClosedLoop& loop, const Mat3& R, double h = 2e-4) {
  const Vec3 n = loop.controller().n, m = loop.controller().m;
  auto f = [&](const Vec3& d) {
    const Mat3 Rd = rotation_exp(d) * R;
    return loop.potential(Rd * n, Rd * m);
  };
  const double f0 = f(Vec3::Zero());
  Mat3 Hs;
  for (int i = 0; i < 3; ++i) {
    const Vec3 ei = h * Vec3::Unit(i);
    Hs(i, i) = (f(ei) - 2.0 * f0 + f(-ei)) / (h * h);
    for (int j = i + 1; j < 3; ++j) {
      const Vec3 ej = h * Vec3::Unit(j);
      Hs(i, j) = (f(ei + ej) - f(ei - ej) - f(-ei + ej) + f(-ei - ej)) / (4.0 * h * h);
      Hs(j, i) = Hs(i, j);
    }
  }
  return Hs;
}

std::vector<std::complex<double>> sorted_eigenvalues(const Eigen::Matrix<double, 6, 6>& A) {
  const Eigen::EigenSolver<Eigen::Matrix<double, 6, 6>> es(A, /*computeEigenvectors=*/false);
  std::vector<std::complex<double>> ev(6);
  for (int i = 0; i < 6; ++i) ev[static_cast<std::size_t>(i)] = es.eigenvalues()[i];
  std::sort(ev.begin(), ev.end(), [](const auto& a, const auto& b) {
    if (a.real() != b.real()) return a.real() < b.real();
    return a.imag() < b.imag();
  });
  return ev;
}

}  // namespace

Eigen::Matrix<double, 6, 6> linearise(const ClosedLoop& loop, const Vec3& alpha, const Vec3& beta,
                                      const Vec3& H) {
  // Steps: attitude perturbations are angles; the rate step is scaled by ω0 so that it is small
  // compared with the natural rates in SI units too. The rate dependence is at most quadratic,
  // so its central differences are exact up to rounding.
  const double h_theta = 1e-5;
  const double h_omega = 1e-5 * std::max(loop.plant().omega0, 1e-12);
  // Kinematics of the convention: α' = δθ'×α = −[α]× δθ', β' = −[β]× δθ'. At ω1 = 0 this is
  // exact to first order, so the least-squares solution of this 6×3 system maps (α', β') to δθ'.
  Eigen::Matrix<double, 6, 3> A;
  A.topRows<3>() = -skew(alpha);
  A.bottomRows<3>() = -skew(beta);
  const auto qr = A.colPivHouseholderQr();

  auto rhs = [&](const Eigen::Matrix<double, 6, 1>& x) {
    const Mat3 Rd = rotation_exp(x.head<3>());
    const State s = make_state(x.tail<3>(), Rd * alpha, Rd * beta, H);
    State ds{};
    loop(s, ds, 0.0);
    return ds;
  };

  Eigen::Matrix<double, 6, 6> Jac;
  for (int j = 0; j < 6; ++j) {
    const double h = j < 3 ? h_theta : h_omega;
    Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Zero();
    x[j] = h;
    const State fp = rhs(x);
    x[j] = -h;
    const State fm = rhs(x);
    Eigen::Matrix<double, 6, 1> dab;  // d(α', β')/dx_j
    Vec3 dw;                          // d(ω1')/dx_j
    for (int i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(i);
      dw[i] = (fp[k] - fm[k]) / (2.0 * h);
      dab[i] = (fp[3 + k] - fm[3 + k]) / (2.0 * h);
      dab[3 + i] = (fp[6 + k] - fm[6 + k]) / (2.0 * h);
    }
    Jac.block<3, 1>(0, j) = qr.solve(dab);
    Jac.block<3, 1>(3, j) = dw;
  }
  return Jac;
}

std::optional<Mat3> rest_attitude_near(const ClosedLoop& loop, const Mat3& R0, const Vec3& H,
                                       double max_distance) {
  const RestResidual g(loop, H);
  // Steps no longer than the distance allowed: a rest point farther away is not the one asked
  // for, and a long first step could jump to another.
  const NewtonResult r =
      newton(g, R0, EquilibriaOptions{}.tol * residual_scale(loop), std::max(max_distance, 1e-6));
  if (!r.converged || !(geodesic_distance(R0, r.R) <= max_distance)) return std::nullopt;
  return r.R;
}

namespace {

// A rest attitude found by Newton: the rotation R from the target and |g(R)|.
struct RestPoint {
  Mat3 R;
  double residual;
};

// Newton from every start; the converged points, one per point closer than dedup_angle (the
// one of smallest residual). Counts the converged starts in `converged`.
std::vector<RestPoint> distinct_rest_points(const RestResidual& g, const std::vector<Mat3>& starts,
                                            double tol_abs, double dedup_angle, int& converged) {
  std::vector<RestPoint> found;
  for (const Mat3& R0 : starts) {
    const NewtonResult r = newton(g, R0, tol_abs);
    if (!r.converged) continue;
    ++converged;
    bool duplicate = false;
    for (RestPoint& f : found) {
      if (geodesic_distance(f.R, r.R) < dedup_angle) {
        if (r.residual < f.residual) f = {r.R, r.residual};
        duplicate = true;
        break;
      }
    }
    if (!duplicate) found.push_back({r.R, r.residual});
  }
  return found;
}

// The Morse index of the rest point R: from the Hessian of U when the rest points are its
// critical points (`potential`), else from the stiffness of the attitude flow.
void set_morse_index(Equilibrium& e, const ClosedLoop& loop, const RestResidual& g, const Mat3& R,
                     bool potential) {
  if (potential) {
    const Eigen::SelfAdjointEigenSolver<Mat3> es(potential_hessian(loop, R),
                                                 Eigen::EigenvaluesOnly);
    e.hessian_eigenvalues = es.eigenvalues();  // ascending
    e.morse_index = static_cast<int>((e.hessian_eigenvalues.array() < 0.0).count());
    const double big = e.hessian_eigenvalues.cwiseAbs().maxCoeff();
    e.degenerate = e.hessian_eigenvalues.cwiseAbs().minCoeff() <= 1e-6 * big;
  } else {
    // S = ∂τ/∂δθ with τ = J g the torque balance: the stiffness of the attitude flow.
    const Mat3 S = loop.body_inertia() * g.jacobian(R);
    const Eigen::EigenSolver<Mat3> es(S, false);
    const auto ev = es.eigenvalues();
    std::array<double, 3> re{ev[0].real(), ev[1].real(), ev[2].real()};
    std::sort(re.begin(), re.end());
    e.hessian_eigenvalues = Vec3(re[0], re[1], re[2]);
    e.morse_index =
        static_cast<int>(std::count_if(re.begin(), re.end(), [](double x) { return x < 0.0; }));
    const double big = ev.cwiseAbs().maxCoeff();
    e.degenerate = ev.cwiseAbs().minCoeff() <= 1e-6 * big;
  }
}

// The eigenvalues of the linearised loop at e and how many are unstable, stable and neutral.
void set_linear_stability(Equilibrium& e, const ClosedLoop& loop) {
  e.eigenvalues = sorted_eigenvalues(linearise(loop, e.alpha, e.beta));
  double big = 0.0;
  for (const auto& z : e.eigenvalues) big = std::max(big, std::abs(z));
  const double eps = 1e-6 * big;
  for (const auto& z : e.eigenvalues) {
    if (z.real() > eps) {
      ++e.n_unstable;
    } else if (z.real() < -eps) {
      ++e.n_stable;
    } else {
      ++e.n_neutral;
    }
  }
}

// The equilibrium at rest point p: its attitude, U, Morse index and linear stability.
Equilibrium equilibrium_at(const RestPoint& p, const ClosedLoop& loop, const Controller& control,
                           const RestResidual& g, bool potential) {
  Equilibrium e;
  e.alpha = p.R * control.n;
  e.beta = p.R * control.m;
  e.U = loop.potential(e.alpha, e.beta);
  e.residual = p.residual;
  e.target_distance = geodesic_distance(Mat3::Identity(), p.R);
  set_morse_index(e, loop, g, p.R, potential);
  set_linear_stability(e, loop);
  return e;
}

// Counts the equilibria by Morse index and sets c*, the lowest U of those that are not the
// target; returns whether any is degenerate.
bool count_indices(EquilibriaReport& report) {
  bool degenerate = false;
  for (const Equilibrium& e : report.equilibria) {
    if (e.morse_index >= 0 && e.morse_index <= 3)
      ++report.index_counts[static_cast<std::size_t>(e.morse_index)];
    if (!e.is_target) report.c_star = std::min(report.c_star, e.U);
    degenerate = degenerate || e.degenerate;
  }
  return degenerate;
}

// The Morse check (see the header): c_k ≥ 1 and Σ(−1)^k c_k = 0, inconclusive when an
// equilibrium is degenerate and not applicable to a discontinuous law.
void morse_check(EquilibriaReport& report, bool degenerate, Law law) {
  const auto& c = report.index_counts;
  const int euler = c[0] - c[1] + c[2] - c[3];
  std::ostringstream msg;
  bool counts_ok = true;
  for (int k = 0; k < 4; ++k) {
    if (c[static_cast<std::size_t>(k)] < 1) {
      counts_ok = false;
      msg << "no equilibrium of Morse index " << k << " was found (SO(3) needs at least one); ";
    }
  }
  if (euler != 0) {
    counts_ok = false;
    msg << "c0 - c1 + c2 - c3 = " << euler << " but the Euler characteristic of SO(3) is 0; ";
  }
  if (!counts_ok) {
    msg << "an equilibrium was probably missed: raise the number of starts";
    if (!report.potential) {
      msg << " (with an inexact model only the alternating sum is a theorem, by Poincare-Hopf)";
    }
    msg << ". ";
  }
  if (degenerate) {
    msg << "An equilibrium is degenerate (a Hessian eigenvalue is ~0, as at a bifurcation value "
           "of K), so the Morse counts are not conclusive.";
  }
  report.morse_ok = counts_ok && !degenerate;
  report.morse_message = msg.str();
  // Morse theory and Poincaré–Hopf count the zeros of a continuous vector field; a law that is
  // discontinuous on SO(3) (the quaternion sign rule) is not bound by them.
  if (!law_traits(law).continuous) {
    report.morse_ok = true;
    report.morse_message =
        "not applicable: the law is discontinuous on SO(3) (a sign rule), so the Morse "
        "inequalities do not constrain its rest points";
  }
}

}  // namespace

EquilibriaReport find_equilibria(const Plant& plant_in, const Controller& control,
                                 const EquilibriaOptions& opt,
                                 const PerturbationSet& perturbations) {
  // On an eccentric orbit nothing rests in the orbital frame; the analysis is that of the
  // circular orbit with the same mean motion (EquilibriaReport::eccentricity says so).
  Plant plant = plant_in;
  plant.eccentricity = 0.0;
  const ClosedLoop loop(plant, control, perturbations);
  const RestResidual g(loop);
  EquilibriaReport report;
  report.eccentricity = plant_in.eccentricity;
  report.exact_model =
      (control.model_inertia - plant.inertia).norm() <= 1e-12 * plant.inertia.norm();
  // Whether the rest points are critical points of U is the law's and the perturbations' to
  // say (dynamics/laws/, dynamics/perturbation.hpp), not an assumption of this file.
  report.potential = report.exact_model && law_traits(control.law).potential_equilibria &&
                     perturbations.keeps_potential(control.law);

  const double tol_abs = opt.tol * residual_scale(loop);

  std::vector<Mat3> starts = axis_rotations();
  std::mt19937_64 gen(opt.seed);
  for (int i = 0; i < opt.starts; ++i) starts.push_back(random_rotation(gen));
  for (const RestPoint& p :
       distinct_rest_points(g, starts, tol_abs, opt.dedup_angle, report.newton_converged))
    report.equilibria.push_back(equilibrium_at(p, loop, control, g, report.potential));
  std::stable_sort(report.equilibria.begin(), report.equilibria.end(),
                   [](const Equilibrium& a, const Equilibrium& b) { return a.U < b.U; });

  // The target: the equilibrium nearest to R = I, if within target_angle.
  Equilibrium* nearest = nullptr;
  for (Equilibrium& e : report.equilibria) {
    if (!nearest || e.target_distance < nearest->target_distance) nearest = &e;
  }
  if (nearest && nearest->target_distance <= opt.target_angle) nearest->is_target = true;

  const bool degenerate = count_indices(report);
  morse_check(report, degenerate, control.law);
  return report;
}

}  // namespace basin
