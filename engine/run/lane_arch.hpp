// The lane kernels by kind and instruction set (internal to run/: lanes.cpp and the
// per-instruction-set units lanes_avx2.cpp and lanes_avx512.cpp).
#pragma once

#include <cstddef>
#include <cstdint>

#include "run/lane_kernel.hpp"

namespace basin::lanes {

// What selects a kernel: the law, the Runge–Kutta pair, and principal-axes inertia.
enum class Pair : std::uint8_t { dopri5, dop853 };
struct Kind {
  Law law = Law::full_state;
  Pair pair = Pair::dop853;
  bool principal = true;
};

template <std::size_t W>
using StepFn = void (*)(Slots<W>&);

// The kernel of `kind` over the lane value V (W doubles).
template <class V, std::size_t W>
StepFn<W> step_fn_for(const Kind& k) {
  const auto pick = [&]<Law kLaw>() -> StepFn<W> {
    if (k.pair == Pair::dopri5)
      return k.principal ? &step_lanes<V, kLaw, Dopri5Tableau, true, W>
                         : &step_lanes<V, kLaw, Dopri5Tableau, false, W>;
    return k.principal ? &step_lanes<V, kLaw, Dop853Tableau, true, W>
                       : &step_lanes<V, kLaw, Dop853Tableau, false, W>;
  };
  return k.law == Law::full_state ? pick.template operator()<Law::full_state>()
                                  : pick.template operator()<Law::rate_free>();
}

// Defined in lanes_avx512.cpp and lanes_avx2.cpp, compiled for those instruction sets; call
// them only on a CPU that has them.
StepFn<8> step_fn_avx512(const Kind& k);
StepFn<4> step_fn_avx2(const Kind& k);

}  // namespace basin::lanes
