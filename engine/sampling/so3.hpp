// Rotations and their sampling (SPEC §3 [initial].attitude, [plant] misalignment).
//
// Quaternion convention, the one used everywhere in basin: q = (w, x, y, z) stored in an
// Eigen::Vector4d in that order (w = scalar part first, NOT Eigen::Quaterniond's coefficient
// order), Hamilton product (i² = j² = k² = ijk = −1), unit norm, and active rotation
// R(q) v = q v q*. The quaternion of a rotation by angle θ about unit axis u is
// q = (cos θ/2, sin θ/2 · u), and R(q) = axis_angle(u, θ).
//
// Haar measure on SO(3) in axis–angle form: the axis is uniform on S² and the angle θ has
// density (1 − cos θ)/π on [0, π], CDF (θ − sin θ)/π. tests/sampling/test_so3_statistical.cpp
// checks the samplers below against exactly that.
#pragma once

#include <Eigen/Dense>

#include "dynamics/closed_loop.hpp"
#include "sampling/rng.hpp"

namespace basin {

// R(q) for q = (w, x, y, z). q is normalised here (by the factor 2/|q|²), so the result is a
// rotation matrix to rounding for any nonzero q.
Mat3 rotation_from_quaternion(const Eigen::Vector4d& q);

// Rodrigues: R = I + sin θ [u]× + (1 − cos θ) [u]×², with 1 − cos θ = 2 sin²(θ/2) for accuracy
// at small θ. `unit_axis` must have unit norm.
Mat3 axis_angle(const Vec3& unit_axis, double angle);

// The rotation angle in [0, π]: atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2). Both arguments are
// well-conditioned somewhere in [0, π], so unlike acos((tr R − 1)/2) it is accurate near 0
// and near π.
double rotation_angle(const Mat3& R);

// A uniform unit quaternion (w, x, y, z) by Shoemake's method (Graphics Gems III, 1992):
// three uniforms, exact, no rejection. Consumes 3 words.
Eigen::Vector4d uniform_quaternion(Rng& rng);

// Haar-uniform rotation: rotation_from_quaternion(uniform_quaternion(rng)).
Mat3 uniform_rotation(Rng& rng);

// Uniform on S²: z uniform in [−1, 1] and longitude uniform (Archimedes). Consumes 2 words.
Vec3 uniform_unit_vector(Rng& rng);

// Haar measure restricted to the geodesic ball {R : angle(R) ≤ max_angle} about the identity:
// axis uniform on S² (2 words, drawn first), then the angle with density ∝ (1 − cos θ) on
// [0, max_angle] (1 word), by inverting its CDF (θ − sin θ)/(θmax − sin θmax) with a
// safeguarded Newton iteration. max_angle >= π gives the full Haar measure; max_angle = 0 the
// identity. Requires max_angle >= 0.
Mat3 ball_rotation(Rng& rng, double max_angle);

// θ − sin θ, accurate to rounding also for small θ (where the subtraction would cancel).
double theta_minus_sin(double theta);

// The inverse of θ ↦ θ − sin θ on [0, max_angle] (max_angle <= π): the θ with
// θ − sin θ = t, for 0 <= t <= max_angle − sin(max_angle).
double inverse_theta_minus_sin(double t, double max_angle);

}  // namespace basin
