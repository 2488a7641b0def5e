// Random streams, distributions and rotation utilities (engine/sampling).
//
// Statistical bounds here are 5 standard errors wide unless stated otherwise. For an
// asymptotically normal estimator a two-sided 5-sigma bound is exceeded by chance with
// probability 5.7e-7 per check; with a fixed seed each check is deterministic, and the family
// of ~40 such checks in this file has a false-alarm rate below 3e-5.
#include <algorithm>
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <stdexcept>
#include <vector>

#include "sampling/distributions.hpp"
#include "sampling/rng.hpp"
#include "sampling/so3.hpp"

using namespace basin;

namespace {

struct Moments {
  double mean = 0, var = 0, m4 = 0;  // mean, variance and 4th central moment of the sample
  double min = INFINITY, max = -INFINITY;
  std::size_t n = 0;
};

template <class F>
Moments moments_of(std::size_t n, F&& sample) {
  std::vector<double> x(n);
  Moments m;
  m.n = n;
  for (auto& v : x) {
    v = sample();
    m.mean += v;
    m.min = std::min(m.min, v);
    m.max = std::max(m.max, v);
  }
  m.mean /= static_cast<double>(n);
  for (double v : x) {
    const double d = v - m.mean;
    m.var += d * d;
    m.m4 += d * d * d * d;
  }
  m.var /= static_cast<double>(n - 1);
  m.m4 /= static_cast<double>(n);
  return m;
}

// |sample mean − mu| within 5 standard errors, with the true variance `var`.
void check_mean(const Moments& m, double mu, double var) {
  INFO("mean " << m.mean << " expected " << mu);
  CHECK(std::abs(m.mean - mu) < 5.0 * std::sqrt(var / static_cast<double>(m.n)));
}

// |sample variance − var| within 5 standard errors; the standard error of the sample variance
// is sqrt((mu4 − var²)/n), with mu4 the true 4th central moment.
void check_var(const Moments& m, double var, double mu4) {
  INFO("variance " << m.var << " expected " << var);
  CHECK(std::abs(m.var - var) < 5.0 * std::sqrt((mu4 - var * var) / static_cast<double>(m.n)));
}

double phi(double x) {
  return std::exp(-0.5 * x * x) / std::sqrt(2.0 * kPi);
}
double Phi(double x) {
  return 0.5 * std::erfc(-x / std::sqrt(2.0));
}

Distribution make_normal(double mean, double sigma, double low, double high) {
  Distribution d;
  d.kind = Distribution::Kind::normal;
  d.mean = mean;
  d.sigma = sigma;
  d.low = low;
  d.high = high;
  return d;
}

bool is_rotation(const Mat3& R, double tol = 1e-14) {
  return (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < tol &&
         std::abs(R.determinant() - 1.0) < tol;
}

// Hamilton product of (w, x, y, z) quaternions, written out independently of so3.cpp so
// that the test checks the documented convention R(q) v = q v q*.
Eigen::Vector4d hamilton(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

}  // namespace

TEST_CASE("Philox4x64-10 reproduces the Random123 known-answer vectors", "[rng]") {
  // From Random123's kat_vectors: counter (4 words), key (2 words), expected output.
  struct Kat {
    std::uint64_t ctr[4], key[2], out[4];
  };
  const Kat kats[] = {
      {{0, 0, 0, 0},
       {0, 0},
       {0x16554d9eca36314cULL, 0xdb20fe9d672d0fdcULL, 0xd7e772cee186176bULL,
        0x7e68b68aec7ba23bULL}},
      {{~0ULL, ~0ULL, ~0ULL, ~0ULL},
       {~0ULL, ~0ULL},
       {0x87b092c3013fe90bULL, 0x438c3c67be8d0224ULL, 0x9cc7d7c69cd777b6ULL,
        0xa09caebf594f0ba0ULL}},
      {{0x243f6a8885a308d3ULL, 0x13198a2e03707344ULL, 0xa4093822299f31d0ULL, 0x082efa98ec4e6c89ULL},
       {0x452821e638d01377ULL, 0xbe5466cf34e90c6cULL},
       {0xa528f45403e61d95ULL, 0x38c72dbd566e9788ULL, 0xa5a1610e72fd18b5ULL,
        0x57bd43b5e52b7fe6ULL}},
  };
  for (const Kat& k : kats) {
    std::uint64_t out[4];
    Rng::philox4x64_10(k.ctr, k.key, out);
    for (int i = 0; i < 4; ++i) CHECK(out[i] == k.out[i]);
  }
}

TEST_CASE("Rng: the stream is (seed, index, stream) → Philox block sequence", "[rng]") {
  // Pins the key/counter layout documented in rng.hpp: key = (seed, stream),
  // counter = (block, index, 0, 0). Stored results are replayed through this layout.
  const std::uint64_t seed = 1979, index = 123456789, stream = 6;
  Rng rng(seed, index, stream);
  for (std::uint64_t block = 0; block < 3; ++block) {
    const std::uint64_t ctr[4] = {block, index, 0, 0};
    const std::uint64_t key[2] = {seed, stream};
    std::uint64_t expect[4];
    Rng::philox4x64_10(ctr, key, expect);
    for (int i = 0; i < 4; ++i) CHECK(rng.next_u64() == expect[i]);
  }
}

TEST_CASE("Rng: determinism and separation of streams", "[rng]") {
  auto seq = [](std::uint64_t seed, std::uint64_t index, std::uint64_t stream) {
    Rng r(seed, index, stream);
    std::vector<std::uint64_t> v(1000);
    for (auto& x : v) x = r.next_u64();
    return v;
  };
  const auto base = seq(7, 42, 3);
  CHECK(seq(7, 42, 3) == base);  // same triple, same sequence, regardless of history
  // Any change of one coordinate changes every word (a coincidence has probability 2^-64).
  for (const auto& other : {seq(8, 42, 3), seq(7, 43, 3), seq(7, 42, 4), seq(7, 0, 3)}) {
    int equal = 0;
    for (std::size_t i = 0; i < base.size(); ++i) equal += (other[i] == base[i]);
    CHECK(equal == 0);
  }
  // make_rng is the Stream-typed spelling of the same constructor.
  Rng a = make_rng(7, 42, Stream::attitude);
  Rng b(7, 42, 6);
  for (int i = 0; i < 10; ++i) CHECK(a.next_u64() == b.next_u64());
  // Normals interleave deterministically with the cached second Box–Muller value.
  Rng c(1, 2, 3), d(1, 2, 3);
  for (int i = 0; i < 11; ++i) CHECK(c.normal() == d.normal());
  CHECK(c.uniform01() == d.uniform01());
}

TEST_CASE("Rng: neighbouring indices and streams are uncorrelated", "[rng]") {
  // Pearson correlation of uniform01 between sample i and i+1 (same stream) and between two
  // streams of the same sample, over n pairs: under independence r·sqrt(n) is ~N(0, 1), so
  // |r| < 5/sqrt(n) has false-alarm rate 5.7e-7.
  const int n = 200000;
  auto corr = [&](auto&& pair) {
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    for (int i = 0; i < n; ++i) {
      const auto [x, y] = pair(static_cast<std::uint64_t>(i));
      sx += x, sy += y, sxx += x * x, syy += y * y, sxy += x * y;
    }
    const double N = n;
    return (sxy / N - sx / N * sy / N) /
           std::sqrt((sxx / N - sx * sx / (N * N)) * (syy / N - sy * sy / (N * N)));
  };
  const double r_index = corr([](std::uint64_t i) {
    Rng a(5, i, 1), b(5, i + 1, 1);
    return std::pair{a.uniform01(), b.uniform01()};
  });
  const double r_stream = corr([](std::uint64_t i) {
    Rng a(5, i, 1), b(5, i, 2);
    return std::pair{a.uniform01(), b.uniform01()};
  });
  const double r_seed = corr([](std::uint64_t i) {
    Rng a(5, i, 1), b(6, i, 1);
    return std::pair{a.uniform01(), b.uniform01()};
  });
  const double bound = 5.0 / std::sqrt(static_cast<double>(n));
  CHECK(std::abs(r_index) < bound);
  CHECK(std::abs(r_stream) < bound);
  CHECK(std::abs(r_seed) < bound);
}

TEST_CASE("Rng: uniforms lie in their intervals with the right moments", "[rng]") {
  Rng rng(11, 0, 1);
  const std::size_t n = 1000000;
  const Moments u = moments_of(n, [&] { return rng.uniform01(); });
  CHECK(u.min >= 0.0);
  CHECK(u.max < 1.0);
  // U(0, 1): mean 1/2, variance 1/12, 4th central moment 1/80.
  check_mean(u, 0.5, 1.0 / 12.0);
  check_var(u, 1.0 / 12.0, 1.0 / 80.0);
  const Moments o = moments_of(n, [&] { return rng.uniform_open01(); });
  CHECK(o.min > 0.0);
  CHECK(o.max < 1.0);
  check_mean(o, 0.5, 1.0 / 12.0);
  // 53 bits: every uniform01 value is a multiple of 2^-53.
  for (int i = 0; i < 1000; ++i) {
    const double x = rng.uniform01() * 0x1.0p53;
    CHECK(x == std::floor(x));
  }
}

TEST_CASE("Rng: uniform_index is unbiased", "[rng]") {
  // Counts of 7 categories over n draws: each count is Binomial(n, 1/7); a 5-sigma band per
  // category (false-alarm rate 5.7e-7 each).
  Rng rng(3, 3, 3);
  const int n = 700000, k = 7;
  std::array<int, 7> count{};
  for (int i = 0; i < n; ++i) ++count[rng.uniform_index(k)];
  const double p = 1.0 / k, sd = std::sqrt(n * p * (1 - p));
  for (int c : count) CHECK(std::abs(c - n * p) < 5.0 * sd);
  CHECK(rng.uniform_index(1) == 0);
}

TEST_CASE("Rng: normal has mean 0, variance 1, and normal tails", "[rng]") {
  Rng rng(2024, 17, 7);
  const std::size_t n = 1000000;
  const Moments z = moments_of(n, [&] { return rng.normal(); });
  check_mean(z, 0.0, 1.0);
  check_var(z, 1.0, 3.0);  // N(0, 1): 4th moment 3
  // Excess kurtosis is 0: the sample 4th moment has variance (mu8 − mu4²)/n = (105 − 9)/n.
  CHECK(std::abs(z.m4 - 3.0) < 5.0 * std::sqrt(96.0 / static_cast<double>(n)));
  // P(|Z| > 2) = 0.0455003 and P(Z < −1) = 0.158655, binomial 5-sigma bands.
  Rng r2(2024, 18, 7);
  int tail2 = 0, below1 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = r2.normal();
    tail2 += std::abs(x) > 2.0;
    below1 += x < -1.0;
  }
  const double N = static_cast<double>(n);
  for (auto [count, p] : {std::pair{tail2, 2.0 * Phi(-2.0)}, std::pair{below1, Phi(-1.0)}}) {
    CHECK(std::abs(count - N * p) < 5.0 * std::sqrt(N * p * (1 - p)));
  }
}

TEST_CASE("draw: literal and uniform", "[distributions]") {
  Rng rng(1, 1, 1);
  CHECK(draw(Distribution::literal_of(3.25), rng) == 3.25);
  Distribution d;
  d.kind = Distribution::Kind::uniform;
  d.low = -2.0;
  d.high = 5.0;
  const Moments m = moments_of(1000000, [&] { return draw(d, rng); });
  CHECK(m.min >= -2.0);
  CHECK(m.max <= 5.0);
  const double w = 7.0;
  check_mean(m, 1.5, w * w / 12.0);
  check_var(m, w * w / 12.0, std::pow(w, 4) / 80.0);
  CHECK(d.nominal() == 1.5);
}

TEST_CASE("draw: truncated normal redraws inside its bounds", "[distributions]") {
  // N(1, 2²) truncated to the asymmetric window [−0.5, 2]: in standard units a = −0.75, b = 0.5.
  const double mu = 1.0, sigma = 2.0, low = -0.5, high = 2.0;
  const Distribution d = make_normal(mu, sigma, low, high);
  Rng rng(9, 9, 9);
  const Moments m = moments_of(1000000, [&] { return draw(d, rng); });
  CHECK(m.min >= low);
  CHECK(m.max <= high);
  // Truncated-normal moments: with a, b standardised bounds and Z = Φ(b) − Φ(a),
  // mean = μ + σ (φ(a) − φ(b))/Z, var = σ² [1 + (aφ(a) − bφ(b))/Z − ((φ(a) − φ(b))/Z)²].
  const double a = (low - mu) / sigma, b = (high - mu) / sigma, Z = Phi(b) - Phi(a);
  const double dm = (phi(a) - phi(b)) / Z;
  const double mean = mu + sigma * dm;
  const double var = sigma * sigma * (1.0 + (a * phi(a) - b * phi(b)) / Z - dm * dm);
  check_mean(m, mean, var);
  // The 4th central moment of the truncated law is taken from the sample (consistent estimate).
  check_var(m, var, m.m4);
  // Clipping would put an atom at the bounds; redrawing never returns a bound exactly here.
  Rng r2(9, 10, 9);
  int at_bound = 0;
  for (int i = 0; i < 100000; ++i) {
    const double x = draw(d, r2);
    at_bound += (x == low || x == high);
  }
  CHECK(at_bound == 0);
  // Nominal: the mean, clamped into the window.
  CHECK(d.nominal() == 1.0);
  CHECK(make_normal(5.0, 1.0, -1.0, 3.0).nominal() == 3.0);
  CHECK(make_normal(-5.0, 1.0, -1.0, 3.0).nominal() == -1.0);
  // Untruncated (default ±inf bounds) is the plain normal.
  const Distribution plain = make_normal(-3.0, 0.5, -INFINITY, INFINITY);
  const Moments p = moments_of(500000, [&] { return draw(plain, rng); });
  check_mean(p, -3.0, 0.25);
  check_var(p, 0.25, 3.0 * 0.0625);
}

TEST_CASE("draw: hopeless truncation throws instead of looping forever", "[distributions]") {
  // P(N(0,1) in [10, 11]) ≈ 7.6e-24: 10^6 redraws all fail (certainly), so it must throw.
  Rng rng(4, 4, 4);
  CHECK_THROWS_AS(draw(make_normal(0.0, 1.0, 10.0, 11.0), rng), std::runtime_error);
}

TEST_CASE("draw: lognormal", "[distributions]") {
  Distribution d;
  d.kind = Distribution::Kind::lognormal;
  d.median = 2.5;
  d.sigma_log = 0.3;
  Rng rng(6, 6, 6);
  const std::size_t n = 1000000;
  std::vector<double> x(n);
  for (auto& v : x) v = draw(d, rng);
  CHECK(*std::min_element(x.begin(), x.end()) > 0.0);
  // log(x/median) ~ N(0, sigma_log²).
  std::size_t i = 0;
  const Moments l = moments_of(n, [&] { return std::log(x[i++] / d.median); });
  const double s2 = d.sigma_log * d.sigma_log;
  check_mean(l, 0.0, s2);
  check_var(l, s2, 3.0 * s2 * s2);
  // Half of the draws lie below the median (binomial 5-sigma band).
  const auto below = std::count_if(x.begin(), x.end(), [&](double v) { return v < d.median; });
  CHECK(std::abs(static_cast<double>(below) - 0.5 * n) < 5.0 * std::sqrt(0.25 * n));
  // Arithmetic mean median·exp(s²/2), variance (e^{s²} − 1) median² e^{s²}.
  i = 0;
  const Moments raw = moments_of(n, [&] { return x[i++]; });
  const double m2 = d.median * d.median;
  check_mean(raw, d.median * std::exp(0.5 * s2), (std::exp(s2) - 1.0) * m2 * std::exp(s2));
  CHECK(d.nominal() == 2.5);
}

TEST_CASE("draw: choice is uniform over its values", "[distributions]") {
  Distribution d;
  d.kind = Distribution::Kind::choice;
  d.values = {0.5, 7.0, -3.0};
  Rng rng(8, 8, 8);
  const int n = 600000;
  int c0 = 0, c1 = 0, c2 = 0, other = 0;
  for (int i = 0; i < n; ++i) {
    const double v = draw(d, rng);
    if (v == 0.5) {
      ++c0;
    } else if (v == 7.0) {
      ++c1;
    } else if (v == -3.0) {
      ++c2;
    } else {
      ++other;
    }
  }
  CHECK(other == 0);
  const double p = 1.0 / 3.0, sd = std::sqrt(n * p * (1 - p));  // binomial, 5-sigma bands
  for (int c : {c0, c1, c2}) CHECK(std::abs(c - n * p) < 5.0 * sd);
  CHECK(d.nominal() == 0.5);
}

TEST_CASE("draw: vector parameters draw components 0, 1, 2 from one rng", "[distributions]") {
  VectorParam p;
  for (auto& c : p.comp) {
    c.kind = Distribution::Kind::uniform;
    c.low = 0.0;
    c.high = 1.0;
  }
  p.comp[1] = Distribution::literal_of(4.0);  // a literal consumes nothing
  Rng a(1, 2, 3), b(1, 2, 3);
  const Vec3 v = draw(p, a);
  CHECK(v[0] == b.uniform01());
  CHECK(v[1] == 4.0);
  CHECK(v[2] == b.uniform01());
  CHECK(VectorParam::literal_of(Vec3(1, 2, 3)).nominal() == Vec3(1, 2, 3));
  CHECK(p.nominal() == Vec3(0.5, 4.0, 0.5));
}

TEST_CASE("so3: quaternion convention R(q) v = q v q*, Hamilton product", "[so3]") {
  Rng rng(10, 0, 6);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector4d q = uniform_quaternion(rng);
    CHECK(std::abs(q.norm() - 1.0) < 1e-15);
    const Vec3 v = uniform_unit_vector(rng) * 3.0;
    const Eigen::Vector4d qv(0.0, v.x(), v.y(), v.z());
    const Eigen::Vector4d qc(q[0], -q[1], -q[2], -q[3]);
    const Eigen::Vector4d r = hamilton(hamilton(q, qv), qc);
    const Mat3 R = rotation_from_quaternion(q);
    CHECK(is_rotation(R));
    CHECK((R * v - r.tail<3>()).norm() < 1e-14);
    // A non-unit quaternion gives the rotation of its normalisation.
    CHECK((rotation_from_quaternion(2.5 * q) - R).norm() < 1e-14);
  }
  // q = (cos θ/2, sin θ/2 u) is axis_angle(u, θ): a quarter turn about z takes x to y.
  const double t = 0.5 * kPi;
  const Mat3 Rz = rotation_from_quaternion(Eigen::Vector4d(std::cos(t / 2), 0, 0, std::sin(t / 2)));
  CHECK((Rz * Vec3::UnitX() - Vec3::UnitY()).norm() < 1e-15);
  CHECK((Rz - axis_angle(Vec3::UnitZ(), t)).norm() < 1e-15);
  for (int i = 0; i < 100; ++i) {
    const Vec3 u = uniform_unit_vector(rng);
    const double th = kPi * rng.uniform01();
    const Eigen::Vector4d q(std::cos(th / 2), std::sin(th / 2) * u.x(), std::sin(th / 2) * u.y(),
                            std::sin(th / 2) * u.z());
    CHECK((rotation_from_quaternion(q) - axis_angle(u, th)).norm() < 1e-14);
    CHECK(is_rotation(axis_angle(u, th)));
    CHECK((axis_angle(u, th) * u - u).norm() < 1e-15);  // the axis is fixed
  }
}

TEST_CASE("so3: rotation_angle inverts axis_angle to 1e-12, also near 0 and π", "[so3]") {
  const std::vector<double> angles = {0.0,         1e-300,      1e-15,       1e-12,      1e-8,
                                      1e-4,        0.1,         0.5,         1.0,        kPi / 2,
                                      2.0,         3.0,         kPi - 1e-4,  kPi - 1e-6, kPi - 1e-8,
                                      kPi - 1e-10, kPi - 1e-12, kPi - 1e-15, kPi};
  Rng rng(12, 0, 6);
  std::vector<Vec3> axes = {Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(),
                            Vec3(1, 1, 1).normalized()};
  for (int i = 0; i < 20; ++i) axes.push_back(uniform_unit_vector(rng));
  for (const Vec3& u : axes) {
    for (double th : angles) {
      INFO("theta " << th << " axis " << u.transpose());
      const Mat3 R = axis_angle(u, th);
      CHECK(is_rotation(R));
      CHECK(std::abs(rotation_angle(R) - th) < 1e-12);
      // The inverse rotation has the same angle.
      CHECK(std::abs(rotation_angle(R.transpose()) - th) < 1e-12);
    }
  }
  CHECK(rotation_angle(Mat3::Identity()) == 0.0);
  CHECK(std::abs(rotation_angle(Vec3(-1, -1, 1).asDiagonal()) - kPi) < 1e-15);
}

TEST_CASE("so3: θ − sin θ and its inverse are accurate over [0, π]", "[so3]") {
  // Small θ: θ³/6 − θ⁵/120 + θ⁷/5040 is exact to ~θ⁹/362880, far below rounding for θ ≤ 1e-2.
  for (double th : {1e-6, 1e-4, 1e-3, 1e-2}) {
    const double ref = th * th * th * (1.0 / 6 - th * th / 120 + th * th * th * th / 5040);
    CHECK(std::abs(theta_minus_sin(th) - ref) <= 1e-15 * ref);
  }
  // Around the switch at θ = 1 the series and the direct formula agree.
  CHECK(std::abs(theta_minus_sin(std::nextafter(1.0, 0.0)) - (1.0 - std::sin(1.0))) < 1e-15);
  CHECK(theta_minus_sin(0.0) == 0.0);
  CHECK(theta_minus_sin(kPi) == kPi - std::sin(kPi));
  // Round trips θ → t → θ over the whole range, relative accuracy 1e-13.
  for (double th : {1e-7, 1e-5, 1e-3, 0.01, 0.1, 0.5, 0.9999, 1.0, 1.5, 2.5, 3.0, 3.1, kPi}) {
    for (double tmax : {kPi, 3.0, 2.0, 1.0, 0.5236, 0.1}) {
      if (th > tmax) continue;
      const double back = inverse_theta_minus_sin(theta_minus_sin(th), tmax);
      INFO("theta " << th << " max " << tmax);
      CHECK(std::abs(back - th) <= 1e-13 * th);
    }
  }
  CHECK(inverse_theta_minus_sin(0.0, 1.0) == 0.0);
  CHECK(inverse_theta_minus_sin(10.0, 1.0) == 1.0);
}

TEST_CASE("so3: samplers return rotations, and ball_rotation stays in its ball", "[so3]") {
  Rng rng(13, 0, 6);
  const double max_angle = 30.0 * kPi / 180.0;
  for (int i = 0; i < 20000; ++i) {
    CHECK(is_rotation(uniform_rotation(rng)));
    const Mat3 B = ball_rotation(rng, max_angle);
    CHECK(is_rotation(B));
    CHECK(rotation_angle(B) <= max_angle + 1e-15);
    CHECK(std::abs(uniform_unit_vector(rng).norm() - 1.0) < 1e-15);
  }
  // Edge cases of the ball: zero radius is the identity; any radius ≥ π is all of SO(3).
  CHECK(ball_rotation(rng, 0.0) == Mat3::Identity());
  CHECK(is_rotation(ball_rotation(rng, 10.0)));
  // A ball sample consumes the same 3 words whatever its radius.
  Rng a(1, 1, 6), b(1, 1, 6);
  ball_rotation(a, 0.1);
  ball_rotation(b, 2.0);
  CHECK(a.next_u64() == b.next_u64());
}

// Hidden ([.]): run with `test_sampling "[.bench]"` to print the cost per draw. It reports
// process CPU time (std::clock), which a loaded machine distorts less than wall time.
TEST_CASE("bench: ns per draw", "[.bench]") {
  const int n = 10000000;
  Rng rng(1, 0, 6);
  double sink = 0;
  auto time = [&](const char* name, auto&& f) {
    const std::clock_t t0 = std::clock();
    for (int i = 0; i < n; ++i) sink += f();
    const std::clock_t t1 = std::clock();
    std::printf("%-22s %6.1f ns/draw (CPU)\n", name,
                1e9 * static_cast<double>(t1 - t0) / CLOCKS_PER_SEC / n);
  };
  time("next_u64", [&] { return static_cast<double>(rng.next_u64()); });
  time("uniform01", [&] { return rng.uniform01(); });
  time("normal", [&] { return rng.normal(); });
  time("uniform_rotation", [&] { return uniform_rotation(rng)(0, 1); });
  time("ball_rotation(30 deg)", [&] { return ball_rotation(rng, 0.5235987755982988)(0, 1); });
  time("make_rng+rotation", [&] {
    static std::uint64_t i = 0;
    Rng r = make_rng(1979, i++, Stream::attitude);
    return uniform_rotation(r)(0, 1);
  });
  std::printf("(checksum %g)\n", sink);
  CHECK(std::isfinite(sink));
}
