#include "sampling/target.hpp"

#include <Eigen/Eigenvalues>
#include <cassert>

#include "sampling/so3.hpp"

namespace basin {

std::pair<Vec3, Vec3> random_target(Rng& rng) {
  // The columns of a Haar rotation R: R e1 is uniform on S², and R e2 given R e1 is uniform on
  // the perpendicular circle (the stabiliser of e1 acts transitively on it).
  const Mat3 R = uniform_rotation(rng);
  return {R.col(0), R.col(1)};
}

Mat3 principal_axes(const Mat3& inertia) {
  const bool diagonal = inertia(0, 1) == 0.0 && inertia(0, 2) == 0.0 && inertia(1, 2) == 0.0 &&
                        inertia(1, 0) == 0.0 && inertia(2, 0) == 0.0 && inertia(2, 1) == 0.0;
  if (diagonal) return Mat3::Identity();  // exact axes, in body order
  Eigen::SelfAdjointEigenSolver<Mat3> es(inertia);
  Mat3 V = es.eigenvectors();
  if (V.determinant() < 0.0) V.col(2) = -V.col(2).eval();  // a right-handed triad
  return V;
}

std::pair<Vec3, Vec3> principal_target(Rng& rng, const Mat3& inertia) {
  const Mat3 V = principal_axes(inertia);
  // Six signed axes for n: axis i = k / 2, sign by k % 2.
  const std::uint64_t k = rng.uniform_index(6);
  const int i = static_cast<int>(k / 2);
  const double sn = k % 2 == 0 ? 1.0 : -1.0;
  // Four signed axes perpendicular to n: the two other axes, each with both signs.
  const std::uint64_t j = rng.uniform_index(4);
  const int other = (i + 1 + static_cast<int>(j / 2)) % 3;
  const double sm = j % 2 == 0 ? 1.0 : -1.0;
  return {sn * V.col(i), sm * V.col(other)};
}

std::pair<Vec3, Vec3> draw_target(TargetKind kind, std::uint64_t seed, std::uint64_t index,
                                  const Mat3& inertia) {
  Rng rng = make_rng(seed, index, Stream::target);
  switch (kind) {
    case TargetKind::random:
      return random_target(rng);
    case TargetKind::principal:
      return principal_target(rng, inertia);
    case TargetKind::fixed:
      break;
  }
  assert(false && "draw_target: the fixed target is not drawn");
  return {Vec3::UnitZ(), Vec3::UnitY()};
}

}  // namespace basin
