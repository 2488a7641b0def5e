// The vocabulary of basin's geometry: fixed-size vectors and matrices, the constants, and the
// robust angle of two vectors. The bottom of the layer stack: it depends on Eigen only.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <limits>

namespace basin {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
inline constexpr double kDegPerRad = 180.0 / kPi;
inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The cross-product matrix [u]×, with [u]× v = u × v.
inline Mat3 skew(const Vec3& u) {
  Mat3 K;
  K << 0.0, -u.z(), u.y(),  //
      u.z(), 0.0, -u.x(),   //
      -u.y(), u.x(), 0.0;
  return K;
}

// Robust angle between two vectors: atan2(|a×b|, a·b). Never acos of a dot product (it is
// ill-conditioned near 0 and π and breaks when the vectors are not exactly unit).
inline double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace basin
