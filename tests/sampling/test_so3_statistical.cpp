// Goodness of fit of the SO(3) samplers against the Haar measure (label: statistical).
//
// Haar measure in axis–angle form: axis uniform on S², angle θ with density (1 − cos θ)/π on
// [0, π], CDF F(θ) = (θ − sin θ)/π. The ball sampler must follow the same density truncated to
// [0, θmax]: F(θ) = (θ − sin θ)/(θmax − sin θmax).
//
// Every goodness-of-fit check below is run at a false-alarm rate of α = 1e-3 with a fixed seed:
//  * Kolmogorov–Smirnov: Stephens' statistic D·(√n + 0.12 + 0.11/√n) against the asymptotic
//    Kolmogorov quantile c(α), the root of 2 Σ_k (−1)^(k−1) exp(−2k²c²) = α: c(1e-3) ≈ 1.9495,
//    i.e. D < 0.01378 for n = 20000.
//  * Chi-square on 20 equal-probability bins (expected 1000 per bin), 19 degrees of freedom:
//    critical value χ²₁₉(1 − 1e-3) ≈ 43.82 (Boost.Math).
// There are 10 such checks of correct samplers (and 9 entry means at 5 sigma, 5.7e-7 each), so
// for a freshly chosen seed the family would raise a false alarm with probability below 1%.
// Each test also feeds a deliberately wrong sampler through the same statistic and requires it
// to be rejected, which shows the checks have power against the errors they are meant to catch.
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <functional>
#include <vector>

#include "sampling/rng.hpp"
#include "sampling/so3.hpp"

using namespace basin;

namespace {

constexpr int kN = 20000;
constexpr double kAlpha = 1e-3;
constexpr int kBins = 20;
const double kBallMax = 30.0 * kPi / 180.0;

using Cdf = std::function<double(double)>;

// The Kolmogorov quantile c(α) by bisection on the (alternating, rapidly converging) series.
double kolmogorov_critical(double alpha) {
  auto tail = [](double c) {
    double s = 0.0;
    for (int k = 1; k <= 100; ++k) {
      s += ((k % 2) ? 2.0 : -2.0) * std::exp(-2.0 * k * k * c * c);
    }
    return s;
  };
  double lo = 0.3, hi = 5.0;  // tail(0.3) ≈ 1, tail(5) ≈ 4e-22
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (tail(mid) > alpha ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// Stephens' modified KS statistic D·(√n + 0.12 + 0.11/√n) of `x` against `cdf`.
double ks_statistic(std::vector<double> x, const Cdf& cdf) {
  std::sort(x.begin(), x.end());
  const double n = static_cast<double>(x.size());
  double d = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double f = cdf(x[i]);
    d = std::max({d, static_cast<double>(i + 1) / n - f, f - static_cast<double>(i) / n});
  }
  return d * (std::sqrt(n) + 0.12 + 0.11 / std::sqrt(n));
}

// Pearson's chi-square on `bins` equal-probability bins of `cdf` over [lo, hi]. The bin edges
// are found by bisection on the CDF itself, independently of the samplers' own inversion.
double chi_square_statistic(const std::vector<double>& x, const Cdf& cdf, double lo, double hi,
                            int bins) {
  std::vector<double> edges(static_cast<std::size_t>(bins) + 1);
  edges.front() = lo;
  edges.back() = hi;
  for (int k = 1; k < bins; ++k) {
    const double p = static_cast<double>(k) / bins;
    double a = lo, b = hi;
    for (int i = 0; i < 100; ++i) {
      const double mid = 0.5 * (a + b);
      (cdf(mid) < p ? a : b) = mid;
    }
    edges[static_cast<std::size_t>(k)] = 0.5 * (a + b);
  }
  std::vector<double> count(static_cast<std::size_t>(bins), 0.0);
  for (double v : x) {
    const auto it = std::upper_bound(edges.begin() + 1, edges.end() - 1, v);
    ++count[static_cast<std::size_t>(it - (edges.begin() + 1))];
  }
  const double expected = static_cast<double>(x.size()) / bins;
  double chi2 = 0.0;
  for (double c : count) chi2 += (c - expected) * (c - expected) / expected;
  return chi2;
}

double chi_square_critical(int dof, double alpha) {
  return boost::math::quantile(
      boost::math::complement(boost::math::chi_squared(static_cast<double>(dof)), alpha));
}

double haar_angle_cdf(double th) {
  return theta_minus_sin(th) / kPi;
}
double ball_angle_cdf(double th) {
  return theta_minus_sin(th) / theta_minus_sin(kBallMax);
}
double uniform_pm1_cdf(double z) {
  return std::clamp(0.5 * (z + 1.0), 0.0, 1.0);
}

template <class Sampler>
std::vector<double> angles_of(Rng& rng, Sampler&& sample) {
  std::vector<double> th(kN);
  for (auto& t : th) t = rotation_angle(sample(rng));
  return th;
}

// The critical values used everywhere, checked once against their published values.
const double kKsCrit = kolmogorov_critical(kAlpha);
const double kChi2Crit = chi_square_critical(kBins - 1, kAlpha);

// Wrong sampler 1: random axis, angle uniform on [0, θmax] (ignores the (1 − cos θ) weight).
Mat3 wrong_uniform_angle(Rng& rng, double max_angle) {
  const Vec3 axis = uniform_unit_vector(rng);
  return axis_angle(axis, max_angle * rng.uniform01());
}

// Wrong sampler 2: "uniform Euler angles" — ZYZ angles each uniform, a classic mistake.
Mat3 wrong_euler(Rng& rng) {
  const double a = 2.0 * kPi * rng.uniform01();
  const double b = kPi * rng.uniform01();
  const double c = 2.0 * kPi * rng.uniform01();
  return axis_angle(Vec3::UnitZ(), a) * axis_angle(Vec3::UnitY(), b) * axis_angle(Vec3::UnitZ(), c);
}

// Wrong sampler 3: four uniforms on [−1, 1] normalised without rejecting points outside the
// unit ball, which over-weights the corners of the cube (a subtle, common mistake).
Mat3 wrong_cube_quaternion(Rng& rng) {
  Eigen::Vector4d q;
  for (int i = 0; i < 4; ++i) q[i] = 2.0 * rng.uniform01() - 1.0;
  return rotation_from_quaternion(q);
}

}  // namespace

TEST_CASE("critical values match their published values", "[statistical][so3]") {
  CHECK(kKsCrit == Approx(1.9495).margin(5e-4));
  CHECK(kChi2Crit == Approx(43.82).margin(5e-3));
}

TEST_CASE("uniform_rotation: the rotation angle follows the Haar density", "[statistical][so3]") {
  Rng rng(20240601, 0, static_cast<std::uint64_t>(Stream::attitude));
  const auto th = angles_of(rng, [](Rng& r) { return uniform_rotation(r); });
  const double ks = ks_statistic(th, haar_angle_cdf);
  const double chi2 = chi_square_statistic(th, haar_angle_cdf, 0.0, kPi, kBins);
  INFO("KS " << ks << " (crit " << kKsCrit << "), chi2 " << chi2 << " (crit " << kChi2Crit << ")");
  CHECK(ks < kKsCrit);
  CHECK(chi2 < kChi2Crit);

  // Power: the same tests reject a uniform angle (sup |F − G| = 1/π, 23 times the critical D).
  Rng bad(20240601, 1, 6);
  const auto wrong = angles_of(bad, [](Rng& r) { return wrong_uniform_angle(r, kPi); });
  CHECK(ks_statistic(wrong, haar_angle_cdf) > kKsCrit);
  CHECK(chi_square_statistic(wrong, haar_angle_cdf, 0.0, kPi, kBins) > kChi2Crit);
  // Power against a subtle error: the unrejected cube quaternion. Its KS statistic is about 10
  // here, and it was rejected at every one of 200 seeds tried with n = 20000.
  Rng cube(20240601, 2, 6);
  const auto biased = angles_of(cube, [](Rng& r) { return wrong_cube_quaternion(r); });
  CHECK(ks_statistic(biased, haar_angle_cdf) > kKsCrit);
}

TEST_CASE("uniform_rotation: left-translates are Haar too", "[statistical][so3]") {
  // The Haar measure is invariant: if R is Haar, so is R0·R, so the angle of R0·R follows the
  // same density for any fixed R0. This probes the joint law of axis and angle, which the angle
  // test alone does not.
  const Mat3 R0 = axis_angle(Vec3(1.0, 2.0, 2.0) / 3.0, 2.0);
  Rng rng(20240602, 0, 6);
  const auto th = angles_of(rng, [&](Rng& r) { return Mat3(R0 * uniform_rotation(r)); });
  const double ks = ks_statistic(th, haar_angle_cdf);
  INFO("KS " << ks << " (crit " << kKsCrit << ")");
  CHECK(ks < kKsCrit);
  // Power: Euler angles drawn uniformly are not Haar, and the translated angle shows it
  // (KS ≈ 3.6 here; rejected at every one of 200 seeds tried with n = 20000).
  Rng bad(20240602, 1, 6);
  const auto wrong = angles_of(bad, [&](Rng& r) { return Mat3(R0 * wrong_euler(r)); });
  CHECK(ks_statistic(wrong, haar_angle_cdf) > kKsCrit);
}

TEST_CASE("uniform_rotation: rotated axes are uniform on the sphere", "[statistical][so3]") {
  // Archimedes: a uniform point on S² has its z-component uniform on [−1, 1]. Both R·e3 and
  // R·e1 (different columns of R) are tested, and the mean of every entry of R is 0 with
  // variance 1/3 (5-sigma bounds, 5.7e-7 each).
  Rng rng(20240603, 0, 6);
  std::vector<double> z3(kN), z1(kN);
  Mat3 sum = Mat3::Zero();
  for (int i = 0; i < kN; ++i) {
    const Mat3 R = uniform_rotation(rng);
    z3[static_cast<std::size_t>(i)] = (R * Vec3::UnitZ()).z();
    z1[static_cast<std::size_t>(i)] = (R * Vec3::UnitX()).z();
    sum += R;
  }
  CHECK(ks_statistic(z3, uniform_pm1_cdf) < kKsCrit);
  CHECK(ks_statistic(z1, uniform_pm1_cdf) < kKsCrit);
  CHECK((sum / kN).cwiseAbs().maxCoeff() < 5.0 * std::sqrt(1.0 / (3.0 * kN)));
  // Power: with uniform Euler angles R·e3 has z = cos b with b uniform, which is not uniform.
  Rng bad(20240603, 1, 6);
  std::vector<double> zw(kN);
  for (auto& z : zw) z = (wrong_euler(bad) * Vec3::UnitZ()).z();
  CHECK(ks_statistic(zw, uniform_pm1_cdf) > kKsCrit);
}

TEST_CASE("uniform_unit_vector: z-component uniform from −1 to 1", "[statistical][so3]") {
  Rng rng(20240604, 0, 6);
  std::vector<double> z(kN), x(kN);
  for (int i = 0; i < kN; ++i) {
    const Vec3 u = uniform_unit_vector(rng);
    z[static_cast<std::size_t>(i)] = u.z();
    x[static_cast<std::size_t>(i)] = u.x();  // by symmetry x is uniform on [−1, 1] as well
  }
  CHECK(ks_statistic(z, uniform_pm1_cdf) < kKsCrit);
  CHECK(ks_statistic(x, uniform_pm1_cdf) < kKsCrit);
}

TEST_CASE("ball_rotation(30°): the angle follows the truncated Haar density",
          "[statistical][so3]") {
  Rng rng(20240605, 0, 6);
  std::vector<double> th(kN), axis_z(kN);
  for (int i = 0; i < kN; ++i) {
    const Mat3 R = ball_rotation(rng, kBallMax);
    th[static_cast<std::size_t>(i)] = rotation_angle(R);
    // The axis from R − Rᵀ = 2 sin θ [u]×; θ > 0 almost surely.
    const Vec3 v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
    axis_z[static_cast<std::size_t>(i)] = v.z() / v.norm();
  }
  CHECK(*std::max_element(th.begin(), th.end()) <= kBallMax + 1e-15);
  const double ks = ks_statistic(th, ball_angle_cdf);
  const double chi2 = chi_square_statistic(th, ball_angle_cdf, 0.0, kBallMax, kBins);
  INFO("KS " << ks << " (crit " << kKsCrit << "), chi2 " << chi2 << " (crit " << kChi2Crit << ")");
  CHECK(ks < kKsCrit);
  CHECK(chi2 < kChi2Crit);
  CHECK(ks_statistic(axis_z, uniform_pm1_cdf) < kKsCrit);

  // Power: an angle uniform on [0, θmax] is rejected by both tests.
  Rng bad(20240605, 1, 6);
  const auto wrong = angles_of(bad, [](Rng& r) { return wrong_uniform_angle(r, kBallMax); });
  CHECK(ks_statistic(wrong, ball_angle_cdf) > kKsCrit);
  CHECK(chi_square_statistic(wrong, ball_angle_cdf, 0.0, kBallMax, kBins) > kChi2Crit);
  // Power: the full Haar sampler (not restricted) is rejected against the ball's law — its
  // angles mostly exceed θmax, so the CDF (clamped to 1 there) is far off.
  Rng full(20240605, 2, 6);
  const auto unrestricted = angles_of(full, [](Rng& r) { return uniform_rotation(r); });
  CHECK(ks_statistic(unrestricted, [](double t) { return std::min(1.0, ball_angle_cdf(t)); }) >
        kKsCrit);
}

TEST_CASE("ball_rotation(π) is the Haar measure", "[statistical][so3]") {
  Rng rng(20240606, 0, 6);
  const auto th = angles_of(rng, [](Rng& r) { return ball_rotation(r, kPi); });
  CHECK(ks_statistic(th, haar_angle_cdf) < kKsCrit);
}
