// The one-lane kernels with the hardware's fused multiply-add (integrate_run, basin replay).
// Compiled with -mfma (CMakeLists.txt); its own namespace keeps its copies of the kernel
// templates apart from the baseline's in lanes.cpp (run/lane_kernel.hpp).
#define BASIN_LANE_NS lanes_fma
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"

basin::lanes::StepFn<1> basin::lanes::step_fn_fma(const Kind& k) {
  return BASIN_LANE_NS::step_fn_for<double, 1>(k);
}
