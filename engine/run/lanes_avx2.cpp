// The lane kernels for AVX2 with FMA3 (4 lanes). Compiled with -mavx2 -mfma (CMakeLists.txt);
// its own namespace keeps its copies of the kernel templates apart (run/lane_kernel.hpp).
#define BASIN_LANE_NS lanes_avx2
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"

basin::lanes::StepFn<4> basin::lanes::step_fn_avx2(const Kind& k) {
  return BASIN_LANE_NS::step_fn_for<xsimd::batch<double, xsimd::avx2>, 4>(k);
}
