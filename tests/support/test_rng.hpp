// The physics tests' own generator: a fixed-seed Mersenne twister, so that every run of a test
// sees the same initial conditions on this platform. It is deliberately independent of
// engine/sampling, so that the tests do not trust the code they check.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <random>

#include "dynamics/closed_loop.hpp"

namespace basin::test {

class TestRng {
 public:
  explicit TestRng(std::uint64_t seed) : gen_(seed) {}
  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(gen_);
  }
  double normal(double sigma) { return std::normal_distribution<double>(0.0, sigma)(gen_); }
  Vec3 normal3(double sigma) { return {normal(sigma), normal(sigma), normal(sigma)}; }
  // Haar-uniform rotation: a unit quaternion uniform on S³ is four normalised Gaussians.
  Mat3 rotation() {
    // Drawn one by one: the evaluation order of constructor arguments is unspecified.
    const double w = normal(1.0), x = normal(1.0), y = normal(1.0), z = normal(1.0);
    Eigen::Quaterniond q(w, x, y, z);
    q.normalize();
    return q.toRotationMatrix();
  }
  // A random physical inertia: principal moments uniform in [2, 8] redrawn until they obey the
  // triangle inequality, on randomly rotated principal axes (a general symmetric tensor).
  Mat3 inertia() {
    Vec3 d;
    do {
      d = {uniform(2.0, 8.0), uniform(2.0, 8.0), uniform(2.0, 8.0)};
    } while (d[0] > d[1] + d[2] || d[1] > d[0] + d[2] || d[2] > d[0] + d[1]);
    const Mat3 R = rotation();
    const Mat3 J = R * d.asDiagonal() * R.transpose();
    return 0.5 * (J + J.transpose());
  }

 private:
  std::mt19937_64 gen_;
};

}  // namespace basin::test
