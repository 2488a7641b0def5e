// Sampling of rotations ([initial].attitude, [plant] misalignment). The conventions and the
// deterministic geometry (quaternions, axis-angle, rotation angle) are in model/so3.hpp.
//
// Haar measure on SO(3) in axis–angle form: the axis is uniform on S² and the angle θ has
// density (1 − cos θ)/π on [0, π], CDF (θ − sin θ)/π. tests/sampling/test_so3_statistical.cpp
// checks the samplers below against exactly that.
#pragma once

#include <Eigen/Dense>

#include "model/so3.hpp"
#include "sampling/rng.hpp"

namespace basin {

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
