#include "sampling/so3.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace basin {

Eigen::Vector4d uniform_quaternion(Rng& rng) {
  // Shoemake: with u1 uniform, (sqrt(1 − u1), sqrt(u1)) are the radii of the two orthogonal
  // planes of R⁴, and the two phases are uniform; this is exactly the uniform measure on S³.
  const double u1 = rng.uniform01();
  const double t1 = kTwoPi * rng.uniform01();
  const double t2 = kTwoPi * rng.uniform01();
  const double r1 = std::sqrt(1.0 - u1);
  const double r2 = std::sqrt(u1);
  return {r2 * std::cos(t2), r1 * std::sin(t1), r1 * std::cos(t1), r2 * std::sin(t2)};
}

Mat3 uniform_rotation(Rng& rng) {
  // q and −q give the same rotation, so the uniform measure on S³ maps to the Haar measure.
  return rotation_from_quaternion(uniform_quaternion(rng));
}

Vec3 uniform_unit_vector(Rng& rng) {
  // Archimedes' hat-box theorem: on the unit sphere z is uniform on [−1, 1].
  const double z = 2.0 * rng.uniform01() - 1.0;
  const double phi = kTwoPi * rng.uniform01();
  const double r = std::sqrt(std::max(0.0, (1.0 - z) * (1.0 + z)));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

double theta_minus_sin(double theta) {
  if (std::abs(theta) < 1.0) {
    // θ − sin θ = θ³ Σ_k (−1)^k θ^{2k} / (2k + 3)!, summed to the θ^19/19! term. For |θ| < 1
    // the first omitted term, θ^21/21!, is below 1e-19 of the sum, so this is exact to
    // rounding where the subtraction θ − sin θ would lose up to all its digits.
    const double t2 = theta * theta;
    double s = 1.0 / 121645100408832000.0;  // 1/19!
    s = 1.0 / 355687428096000.0 - t2 * s;   // 1/17!
    s = 1.0 / 1307674368000.0 - t2 * s;     // 1/15!
    s = 1.0 / 6227020800.0 - t2 * s;        // 1/13!
    s = 1.0 / 39916800.0 - t2 * s;          // 1/11!
    s = 1.0 / 362880.0 - t2 * s;            // 1/9!
    s = 1.0 / 5040.0 - t2 * s;              // 1/7!
    s = 1.0 / 120.0 - t2 * s;               // 1/5!
    s = 1.0 / 6.0 - t2 * s;                 // 1/3!
    return theta * t2 * s;
  }
  return theta - std::sin(theta);
}

double inverse_theta_minus_sin(double t, double max_angle) {
  assert(max_angle >= 0.0 && max_angle <= kPi);
  if (!(t > 0.0)) return 0.0;
  if (t >= theta_minus_sin(max_angle)) return max_angle;
  // g(θ) = θ − sin θ is increasing and convex on [0, π] with g(θ) ≤ θ³/6, so cbrt(6t) is a
  // lower bound of the root and exact to O(θ²) for small t. Newton's steps stay inside the
  // bracket [lo, hi] that every evaluation shrinks; a step that would leave it is replaced by
  // bisection, so the iteration always converges (g' = 0 only at θ = 0).
  double lo = 0.0, hi = max_angle;
  double theta = std::clamp(std::cbrt(6.0 * t), lo, hi);
  for (int it = 0; it < 200; ++it) {
    const double h = theta_minus_sin(theta) - t;
    if (h == 0.0) return theta;
    if (h < 0.0) {
      lo = theta;
    } else {
      hi = theta;
    }
    const double sh = std::sin(0.5 * theta);
    const double dg = 2.0 * sh * sh;  // g'(θ) = 1 − cos θ
    double next = dg > 0.0 ? theta - h / dg : 0.5 * (lo + hi);
    // Converged when the Newton step is at the rounding level. Test this before the bracket:
    // the last step is often below half an ulp, so `next` equals θ, which is now a bracket end.
    if (next >= lo && next <= hi && std::abs(next - theta) <= 4e-16 * next) return next;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (hi - lo <= 4e-16 * hi) return next;
    theta = next;
  }
  return theta;  // not reached in practice: in 10^5 draws Newton needed at most 7 evaluations
}

Mat3 ball_rotation(Rng& rng, double max_angle) {
  assert(max_angle >= 0.0);
  const double theta_max = std::min(max_angle, kPi);
  // Haar measure in axis–angle coordinates is (1 − cos θ) dθ dS²(u) / (4π²) (up to the
  // normalisation), i.e. axis and angle are independent; restricting it to θ ≤ θmax only
  // truncates the angle density. The three words are always consumed, so the stream layout
  // does not depend on θmax.
  const Vec3 axis = uniform_unit_vector(rng);
  const double u = rng.uniform01();
  const double theta = inverse_theta_minus_sin(u * theta_minus_sin(theta_max), theta_max);
  return axis_angle(axis, theta);
}

}  // namespace basin
