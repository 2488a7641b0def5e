// Small value checks shared by the TOML reader (io/config_reader.cpp) and validate()
// (io/validate.cpp): allowed intervals, the support of a distribution, truncated-normal mass.
#pragma once

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "model/config.hpp"

namespace basin::checks {

// Tolerances for the target axes: n and m must be unit and orthogonal to this accuracy, so
// that a typed-in vector such as [0.6, 0.8, 0] passes and [0.7, 0.7, 0] does not.
inline constexpr double kUnitTol = 1e-9;

// A normal distribution truncated to [low, high] is sampled by redrawing, at most 10^6 times
// per draw (sampling/distributions.cpp). With mass p kept, a draw fails with probability
// (1 − p)^1e6; at p = 1e-4 that is e^-100, so no study of any size ever meets it. Below this
// mass the truncation is rejected before any work (about 3.7 sigma out on one side).
inline constexpr double kMinTruncatedMass = 1e-4;

// An interval of allowed values, with the words to describe it in a message.
struct Range {
  double lo = -kInf;
  double hi = kInf;
  bool lo_open = false;
  bool hi_open = false;

  bool contains(double v) const {
    const bool above = lo_open ? v > lo : v >= lo;
    const bool below = hi_open ? v < hi : v <= hi;
    return above && below;
  }
  std::string describe() const {
    if (std::isinf(hi)) return fmt::format("{} {:g}", lo_open ? ">" : ">=", lo);
    if (std::isinf(lo)) return fmt::format("{} {:g}", hi_open ? "<" : "<=", hi);
    return fmt::format("in {}{:g}, {:g}{}", lo_open ? "(" : "[", lo, hi, hi_open ? ")" : "]");
  }
};

inline constexpr Range kPositive{0.0, kInf, true, false};
inline constexpr Range kNonNegative{0.0, kInf, false, false};

// The largest |Z| of a normal draw (sampling/rng.hpp: Box-Muller on 53-bit uniforms) and the
// largest |ln x| a lognormal draw may reach (e^700 ~ 1e304, e^-700 ~ 1e-304: finite, normal).
inline constexpr double kMaxNormalDraw = 8.6;
inline constexpr double kMaxLogDraw = 700.0;
inline constexpr Range kOpenUnit{0.0, 1.0, true, true};
inline constexpr Range kClosedUnit{0.0, 1.0, false, false};
inline constexpr Range kEccentricity{0.0, 1.0, false, true};

// The smallest interval holding every value a distribution can draw.
struct Support {
  double lo;
  double hi;
};

inline Support support_of(const Distribution& d) {
  const auto [lo, hi] = d.support();
  return {lo, hi};
}

// Probability that N(mean, sigma) falls in [low, high]. The tails are computed with erfc on
// the side away from the mean so that a far-out interval is not lost to cancellation.
inline double normal_mass(double mean, double sigma, double low, double high) {
  const double a = (low - mean) / sigma;
  const double b = (high - mean) / sigma;
  auto upper_tail = [](double z) { return 0.5 * std::erfc(z / std::sqrt(2.0)); };
  if (a >= 0.0) return upper_tail(a) - upper_tail(b);
  if (b <= 0.0) return upper_tail(-b) - upper_tail(-a);
  return 1.0 - upper_tail(b) - upper_tail(-a);
}

inline std::string fmt_vec(const Vec3& v) {
  return fmt::format("[{:g}, {:g}, {:g}]", v[0], v[1], v[2]);
}

}  // namespace basin::checks
