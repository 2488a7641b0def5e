// The lane kernels by kind and instruction set (internal to run/: lanes.cpp and the
// per-instruction-set units lanes_avx512.cpp, lanes_avx2.cpp, lanes_fma.cpp and lanes_base.cpp).
#pragma once

#include <cstddef>
#include <cstdint>

#include "model/keywords.hpp"
#include "run/lane_slots.hpp"

namespace basin::lanes {

// What selects a kernel: the law (the gyrostat law with its wheels), the Runge–Kutta pair,
// principal-axes inertia, and the orbit (an eccentric one integrates the true anomaly ν). The
// perturbations are per-lane data of every kernel (Slots).
enum class Pair : std::uint8_t { dopri5, dop853 };
struct Kind {
  Law law = Law::full_state;
  Pair pair = Pair::dop853;
  bool principal = true;
  bool eccentric = false;
};

template <std::size_t W>
using StepFn = void (*)(Slots<W>&);

// The kernels of each unit; call one only on a CPU with its instruction set.
StepFn<8> step_fn_avx512(const Kind& k);  // lanes_avx512.cpp, -mavx512f
StepFn<4> step_fn_avx2(const Kind& k);    // lanes_avx2.cpp, -mavx2 -mfma
StepFn<1> step_fn_fma(const Kind& k);     // lanes_fma.cpp, -mfma: one lane, hardware FMA
StepFn<1> step_fn_base(const Kind& k);    // lanes_base.cpp, baseline: one lane, libm's fma

}  // namespace basin::lanes
