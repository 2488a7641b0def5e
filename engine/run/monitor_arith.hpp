// The per-step arithmetic of the monitor and the torque statistics that both the scalar loops
// (monitor.hpp, for run.cpp's loop and the lane driver) and the lanes' quiet steps
// (lane_kernel.hpp) compute, written once over the value type V: double, or a batch of lanes
// whose comparisons give masks. Each caller instantiates it with a tag type of its own (`Unit`),
// so that the copies compiled into the kernel units with their own -m flags are distinct
// functions and never stand in for one another at link time (lane_kernel.hpp says why).
#pragma once

#include <utility>

namespace basin::run_detail {

// The quick tolerance test of one pointing error from its parts s = |a×t|, c = a·t against the
// bounds lo < tan(tol) < hi (ToleranceTest): (surely inside, surely outside). Surely inside:
// c > 0 and s < c·lo; surely outside: c > 0 and s > c·hi, or at least 90 degrees (c < 0, or
// c = 0 < s). Neither for a non-finite or negative part, or near the boundary.
template <class Unit, class V>
[[gnu::always_inline]] inline auto tolerance_sides(const V& s, const V& c, const V& lo,
                                                   const V& hi) {
  const V zero(0.0);
  const auto finite = (s - s) == zero && (c - c) == zero && s >= zero;  // v − v is 0 iff finite
  const auto c_pos = c > zero;
  return std::pair(finite && c_pos && s < c * lo,
                   finite && ((c_pos && s > c * hi) || (!c_pos && (c < zero || s > zero))));
}

// The torque statistics' integrals over one accepted step of length dt by the trapezoid rule
// (ActuatorStats): ∫|M|, ∫|M|², the time at a limit and at the momentum limit, from |M| at both
// ends (nl, nr) and whether a limit (any_l, any_r) and the momentum limit (mom_l, mom_r) acted
// there (1 or 0).
template <class Unit, class V>
[[gnu::always_inline]] inline void add_torque_step(V& effort, V& square, V& saturated,
                                                   V& at_momentum_limit, const V& dt, const V& nl,
                                                   const V& nr, const V& any_l, const V& any_r,
                                                   const V& mom_l, const V& mom_r) {
  const V half = V(0.5) * dt;
  effort = effort + half * (nl + nr);
  square = square + half * (nl * nl + nr * nr);
  saturated = saturated + half * (any_l + any_r);
  at_momentum_limit = at_momentum_limit + half * (mom_l + mom_r);
}

}  // namespace basin::run_detail
