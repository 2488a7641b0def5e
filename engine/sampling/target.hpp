// Target samplers (`control.target`, docs/MODEL.md#study-config): the body axes n and m that
// the control law points at the radial direction and the orbit normal, drawn per sample from
// their own stream (Stream::target) instead of read from control.n and control.m.
#pragma once

#include <utility>

#include "model/keywords.hpp"
#include "model/math.hpp"
#include "sampling/rng.hpp"

namespace basin {

// "random": n and m the first two columns of a Haar-uniform rotation (uniform_rotation), so n
// is uniform on S² and, given n, m is uniform on the great circle perpendicular to it; the pair
// is orthonormal to rounding. Consumes 3 words.
std::pair<Vec3, Vec3> random_target(Rng& rng);

// The principal axes of a symmetric inertia tensor: the columns of an orthonormal matrix, in
// the order of the body axes when `inertia` is diagonal (then exactly the unit vectors e1, e2,
// e3), else in the order of increasing moment (Eigen's SelfAdjointEigenSolver).
Mat3 principal_axes(const Mat3& inertia);

// "principal": n uniform among the six signed principal axes ±a_i of `inertia` (the sampled
// plant's true inertia Θ, misalignment included), then m uniform among the four signed axes
// perpendicular to n: each of the 24 ordered orthonormal pairs of signed axes with
// probability 1/24. Consumes 2 draws of uniform_index.
std::pair<Vec3, Vec3> principal_target(Rng& rng, const Mat3& inertia);

// The target of sample `index` for a sampled kind (random or principal); `inertia` is that
// sample's true inertia (used by principal only).
std::pair<Vec3, Vec3> draw_target(TargetKind kind, std::uint64_t seed, std::uint64_t index,
                                  const Mat3& inertia);

}  // namespace basin
