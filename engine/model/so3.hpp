// Rotations: the conventions and the deterministic geometry of SO(3). Sampling of rotations
// lives in sampling/so3.hpp; this file has no randomness.
//
// Quaternion convention, the one used everywhere in basin: q = (w, x, y, z) stored in an
// Eigen::Vector4d in that order (w = scalar part first, NOT Eigen::Quaterniond's coefficient
// order), Hamilton product (i² = j² = k² = ijk = −1), unit norm, and active rotation
// R(q) v = q v q*. The quaternion of a rotation by angle θ about unit axis u is
// q = (cos θ/2, sin θ/2 · u), and R(q) = axis_angle(u, θ).
//
// Attitude convention: an attitude is R ∈ SO(3) with α = R n, β = R m (body components), so
// R = I is the target; attitude_matrix recovers R from (α, β).
#pragma once

#include "model/math.hpp"

namespace basin {

// R(q) for q = (w, x, y, z). q is normalised here (by the factor 2/|q|²), so the result is a
// rotation matrix to rounding for any nonzero q.
Mat3 rotation_from_quaternion(const Eigen::Vector4d& q);

// Rodrigues: R = I + sin θ [u]× + (1 − cos θ) [u]×², with 1 − cos θ = 2 sin²(θ/2) for accuracy
// at small θ. `unit_axis` must have unit norm.
Mat3 axis_angle(const Vec3& unit_axis, double angle);

// exp([δ]×) for a rotation vector δ (Rodrigues, with a Taylor series near δ = 0).
Mat3 rotation_exp(const Vec3& delta);

// The rotation angle in [0, π]: atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2). Both arguments are
// well-conditioned somewhere in [0, π], so unlike acos((tr R − 1)/2) it is accurate near 0
// and near π.
double rotation_angle(const Mat3& R);

// The rotation vector δ of R (exp([δ]×) = R, |δ| ≤ π): the inverse of rotation_exp away from
// rotations by π, where the axis is ill-conditioned.
Vec3 rotation_log(const Mat3& R);

// The geodesic distance on SO(3): the rotation angle of R1ᵀR2 [rad].
double geodesic_distance(const Mat3& R1, const Mat3& R2);

// R with α = R n and β = R m: R = [α β α×β][n m n×m]ᵀ.
Mat3 attitude_matrix(const Vec3& alpha, const Vec3& beta, const Vec3& n, const Vec3& m);

}  // namespace basin
