#include "model/so3.hpp"

namespace basin {

Mat3 rotation_from_quaternion(const Eigen::Vector4d& q) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  // With s = 2/|q|² this is R(q/|q|) exactly (the formula is homogeneous of degree 0 in q),
  // so rounding in q never makes R non-orthogonal beyond the rounding of R itself.
  const double s = 2.0 / q.squaredNorm();
  Mat3 R;
  R << 1.0 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y),  //
      s * (x * y + w * z), 1.0 - s * (x * x + z * z), s * (y * z - w * x),   //
      s * (x * z - w * y), s * (y * z + w * x), 1.0 - s * (x * x + y * y);
  return R;
}

Mat3 axis_angle(const Vec3& unit_axis, double angle) {
  const Mat3 K = skew(unit_axis);
  const double sh = std::sin(0.5 * angle);
  // 1 − cos θ = 2 sin²(θ/2) has no cancellation at small θ.
  return Mat3::Identity() + std::sin(angle) * K + (2.0 * sh * sh) * (K * K);
}

Mat3 rotation_exp(const Vec3& delta) {
  const double theta = delta.norm();
  const Mat3 K = skew(delta);
  // Rodrigues: exp(K) = I + (sin θ/θ) K + ((1 − cos θ)/θ²) K²; Taylor series near θ = 0.
  double a, b;
  if (theta < 1e-4) {
    const double t2 = theta * theta;
    a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0;
    b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
  } else {
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / (theta * theta);
  }
  return Mat3::Identity() + a * K + b * K * K;
}

double rotation_angle(const Mat3& R) {
  // R − Rᵀ = 2 sin θ [u]×, so |vee(R − Rᵀ)|/2 = sin θ; tr R = 1 + 2 cos θ. atan2 of the pair
  // is accurate where either is (sin near 0 and π, cos near π/2), unlike acos of the trace.
  const Vec3 v(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * v.norm(), 0.5 * (R.trace() - 1.0));
}

Vec3 rotation_log(const Mat3& R) {
  const Vec3 v = 0.5 * Vec3(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // sin θ u
  const double theta = rotation_angle(R);
  const double s = v.norm();
  // θ/sin θ → 1 as θ → 0 (its series to θ² is exact there to rounding).
  const double f = s > 1e-8 ? theta / s : 1.0 + theta * theta / 6.0;
  return f * v;
}

double geodesic_distance(const Mat3& R1, const Mat3& R2) {
  return rotation_angle(R1.transpose() * R2);
}

Mat3 attitude_matrix(const Vec3& alpha, const Vec3& beta, const Vec3& n, const Vec3& m) {
  Mat3 A, B;
  A << alpha, beta, alpha.cross(beta);
  B << n, m, n.cross(m);
  return A * B.transpose();
}

}  // namespace basin
