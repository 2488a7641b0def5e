// The target samplers of control.target (sampling/target.hpp; label: statistical).
//
// "random": n, m are the first two columns of a Haar rotation, so (i) they are orthonormal, (ii)
// n is uniform on S² (its z component uniform on [−1, 1], its longitude uniform), (iii) given n,
// m is uniform on the circle perpendicular to n, and (iv) the rotation [n m n×m] is Haar, its
// angle θ with CDF (θ − sin θ)/π. "principal": n, m are signed principal axes of the sampled
// true inertia Θ, n ⟂ m, and each of the 24 ordered pairs has probability 1/24.
//
// Goodness of fit: chi-square on 20 equal-probability bins (19 degrees of freedom) and on the 24
// pairs (23 degrees of freedom), each at a false-alarm rate of α = 1e-3 with a fixed seed
// (critical values from Boost.Math). Six such checks of correct samplers: for a freshly chosen
// seed the family would raise a false alarm with probability below 0.6 %. A deliberately
// wrong sampler (n uniform in the cube, normalised) must be rejected by the same statistic.
#include <array>
#include <boost/math/distributions/chi_squared.hpp>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <functional>
#include <vector>

#include "model/so3.hpp"
#include "sampling/rng.hpp"
#include "sampling/so3.hpp"
#include "sampling/target.hpp"
#include "study/sample.hpp"

using namespace basin;

namespace {

constexpr int kN = 20000;
constexpr double kAlpha = 1e-3;
constexpr int kBins = 20;

double chi2_critical(int dof) {
  return boost::math::quantile(boost::math::chi_squared(dof), 1.0 - kAlpha);
}

// Chi-square of values u in [0, 1) (a probability integral transform) on kBins equal bins.
double chi2_uniform(const std::vector<double>& u) {
  std::vector<double> count(kBins, 0.0);
  for (double x : u) count[std::min(kBins - 1, static_cast<int>(x * kBins))] += 1.0;
  const double e = static_cast<double>(u.size()) / kBins;
  double c = 0.0;
  for (double k : count) c += (k - e) * (k - e) / e;
  return c;
}

Vec3 vec(const double* p) {
  return {p[0], p[1], p[2]};
}

double wrap01(double phi) {  // an angle in (−π, π] to [0, 1)
  double u = (phi + kPi) / kTwoPi;
  return u >= 1.0 ? 0.0 : u;
}

}  // namespace

TEST_CASE("target sampler random: orthonormal pairs", "[sampling][target]") {
  for (std::uint64_t i = 0; i < 5000; ++i) {
    Rng rng = make_rng(11, i, Stream::target);
    const auto [n, m] = random_target(rng);
    REQUIRE(std::abs(n.norm() - 1.0) < 1e-14);
    REQUIRE(std::abs(m.norm() - 1.0) < 1e-14);
    REQUIRE(std::abs(n.dot(m)) < 1e-14);
  }
}

TEST_CASE("target sampler random: Haar uniform (chi-square at 1e-3, fixed seed)",
          "[sampling][target][statistical]") {
  std::vector<double> nz, nphi, m_on_circle, angle;
  for (std::uint64_t i = 0; i < kN; ++i) {
    Rng rng = make_rng(2024, i, Stream::target);
    const auto [n, m] = random_target(rng);
    nz.push_back(0.5 * (n.z() + 1.0));  // uniform on [0, 1] by Archimedes
    nphi.push_back(wrap01(std::atan2(n.y(), n.x())));
    // The angle of m on the circle ⟂ n, measured from the projection of a fixed axis: uniform.
    const Vec3 ref = std::abs(n.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    const Vec3 e1 = (ref - ref.dot(n) * n).normalized();
    const Vec3 e2 = n.cross(e1);
    m_on_circle.push_back(wrap01(std::atan2(m.dot(e2), m.dot(e1))));
    Mat3 R;
    R.col(0) = n;
    R.col(1) = m;
    R.col(2) = n.cross(m);
    const double th = rotation_angle(R);
    angle.push_back(std::min(0.999999999, theta_minus_sin(th) / kPi));  // Haar CDF
  }
  const double crit = chi2_critical(kBins - 1);
  CHECK(chi2_uniform(nz) < crit);
  CHECK(chi2_uniform(nphi) < crit);
  CHECK(chi2_uniform(m_on_circle) < crit);
  CHECK(chi2_uniform(angle) < crit);

  // Power: n uniform in the cube and normalised is not uniform on S²; its z is rejected.
  std::vector<double> bad;
  for (std::uint64_t i = 0; i < kN; ++i) {
    Rng rng = make_rng(2024, i, Stream::target);
    const Vec3 v(2 * rng.uniform01() - 1, 2 * rng.uniform01() - 1, 2 * rng.uniform01() - 1);
    bad.push_back(0.5 * (v.normalized().z() + 1.0));
  }
  CHECK(chi2_uniform(bad) > crit);
}

TEST_CASE(
    "target sampler principal: signed principal axes of the true inertia, 24 pairs "
    "equally likely (chi-square at 1e-3)",
    "[sampling][target][statistical]") {
  // A misaligned inertia: diag(1, 2, 3) turned by 0.7 rad about a skew axis.
  const Mat3 Rm = axis_angle(Vec3(1, 2, 3).normalized(), 0.7);
  const Mat3 theta = Rm * Vec3(1.0, 2.0, 3.0).asDiagonal() * Rm.transpose();
  const Mat3 V = principal_axes(theta);
  REQUIRE((V.transpose() * V - Mat3::Identity()).norm() < 1e-13);
  std::array<double, 24> count{};
  for (std::uint64_t i = 0; i < 24000; ++i) {
    Rng rng = make_rng(77, i, Stream::target);
    const auto [n, m] = principal_target(rng, theta);
    // Eigenvectors of Θ: Θ n = (nᵀΘn) n.
    REQUIRE((theta * n - n.dot(theta * n) * n).norm() < 1e-12);
    REQUIRE((theta * m - m.dot(theta * m) * m).norm() < 1e-12);
    REQUIRE(std::abs(n.dot(m)) < 1e-13);
    // Which of the 24 pairs: axis and sign of n, then of m.
    int in = -1, im = -1;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(std::abs(n.dot(V.col(k))) - 1.0) < 1e-12) in = 2 * k + (n.dot(V.col(k)) < 0);
      if (std::abs(std::abs(m.dot(V.col(k))) - 1.0) < 1e-12) im = 2 * k + (m.dot(V.col(k)) < 0);
    }
    REQUIRE(in >= 0);
    REQUIRE(im >= 0);
    REQUIRE(in / 2 != im / 2);
    const int other = (im / 2 - in / 2 + 3) % 3 - 1;  // 0 or 1: which of the two other axes
    count[static_cast<std::size_t>(in * 4 + other * 2 + im % 2)] += 1.0;
  }
  double chi2 = 0.0;
  for (double c : count) chi2 += (c - 1000.0) * (c - 1000.0) / 1000.0;
  CHECK(chi2 < chi2_critical(23));

  // A diagonal Θ gives exactly the signed unit vectors.
  Rng rng = make_rng(5, 0, Stream::target);
  const auto [n, m] = principal_target(rng, Vec3(1.0, 2.0, 2.5).asDiagonal());
  CHECK(n.cwiseAbs().maxCoeff() == 1.0);
  CHECK(m.cwiseAbs().maxCoeff() == 1.0);
  CHECK(n.cwiseAbs().sum() == 1.0);
}

TEST_CASE("control.target in draw_sample: per-sample target from its own stream",
          "[sampling][target]") {
  StudyConfig cfg;
  cfg.inertia.comp[0] = Distribution::literal_of(0.3);
  cfg.inertia.comp[1].kind = DistKind::uniform;
  cfg.inertia.comp[1].low = 0.5;
  cfg.inertia.comp[1].high = 1.0;
  cfg.inertia.comp[2] = Distribution::literal_of(1.0);
  cfg.inertia_misalignment_deg = Distribution::literal_of(20.0);
  StudyConfig fixed = cfg;
  for (TargetKind kind : {TargetKind::random, TargetKind::principal}) {
    cfg.target = kind;
    for (std::uint64_t i = 0; i < 50; ++i) {
      RunRecord rec;
      const RunInput in = draw_sample(cfg, i, &rec);
      const Vec3 n = in.control.n, m = in.control.m;
      const auto [rn, rm] = run_target(rec, cfg);
      CHECK(rn == n);  // recorded for replay, the census and the maps
      CHECK(rm == m);
      // The initial attitude is R n, R m with the same R as for the fixed target: the other
      // streams do not move.
      RunRecord rf;
      draw_sample(fixed, i, &rf);
      const Mat3 R = attitude_matrix(vec(rf.alpha0), vec(rf.beta0), fixed.n, fixed.m);
      CHECK((R * n - vec(rec.alpha0)).norm() < 1e-14);
      CHECK((R * m - vec(rec.beta0)).norm() < 1e-14);
      CHECK(std::memcmp(rec.inertia, rf.inertia, sizeof rec.inertia) == 0);
      if (kind == TargetKind::principal) {
        const Mat3& th = in.plant.inertia;
        CHECK((th * n - n.dot(th * n) * n).norm() < 1e-12);
        CHECK((th * m - m.dot(th * m) * m).norm() < 1e-12);
      }
    }
  }
  // A fixed target records nothing.
  RunRecord rec;
  draw_sample(fixed, 3, &rec);
  CHECK(Vec3(rec.n[0], rec.n[1], rec.n[2]) == Vec3::Zero());
}
