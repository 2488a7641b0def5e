// Turning random 64-bit words into doubles, written out once so that every generator in basin
// (the per-sample Philox streams of sampling/rng.hpp, the seeded starts of the equilibrium
// search, the Monte Carlo p-values of stats/stats) maps bits to numbers the same way on
// every platform. std::uniform_real_distribution and std::normal_distribution are not used:
// their algorithms differ between standard libraries.
#pragma once

#include <cmath>
#include <cstdint>
#include <utility>

#include "model/math.hpp"

namespace basin {

// In [0, 1): the top 53 bits of a word, scaled by 2^-53, so every value is a multiple of
// 2^-53 and is produced with probability 2^-53.
inline double unit_interval(std::uint64_t word) {
  return static_cast<double>(word >> 11) * 0x1.0p-53;
}

// In (0, 1): (k + 1/2) 2^-52 with k the top 52 bits. (2k + 1) < 2^53 is exact in a double,
// so the result can never round to 0 or 1 (a 53-bit variant would round 1 − 2^-54 to 1).
inline double open_unit_interval(std::uint64_t word) {
  return (static_cast<double>(word >> 12) + 0.5) * 0x1.0p-52;
}

// Two independent standard normals from u_open in (0, 1) and u in [0, 1), by the Box–Muller
// transform (exact, not an approximation). u_open keeps the logarithm finite; the radius is at
// most sqrt(2·52 ln 2) ≈ 8.5.
inline std::pair<double, double> box_muller(double u_open, double u) {
  const double r = std::sqrt(-2.0 * std::log(u_open));
  const double phi = kTwoPi * u;
  return {r * std::cos(phi), r * std::sin(phi)};
}

}  // namespace basin
