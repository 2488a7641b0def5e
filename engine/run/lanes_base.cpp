// The one-lane kernels with the baseline instruction set (x86-64 without FMA: libm's fma, as
// exactly rounded as the instruction), for a CPU without FMA and for the tests. Its own
// translation unit, like the other kernels (run/lane_kernel.hpp), so that the driver in
// lanes.cpp stays light to compile.
#define BASIN_LANE_NS lanes_base
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"

basin::lanes::StepFn<1> basin::lanes::step_fn_base(const Kind& k) {
  return BASIN_LANE_NS::step_fn_for<double, 1>(k);
}
