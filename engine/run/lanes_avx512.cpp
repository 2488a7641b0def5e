// The lane kernels for AVX-512 (8 lanes). Compiled with -mavx512f (CMakeLists.txt); its own
// namespace keeps its copies of the kernel templates apart (run/lane_kernel.hpp).
#define BASIN_LANE_NS lanes_avx512
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"
#include "run/lane_kernel.hpp"

basin::lanes::StepFn<8> basin::lanes::step_fn_avx512(const Kind& k) {
  return BASIN_LANE_NS::step_fn_for<xsimd::batch<double, xsimd::avx512f>, 8>(k);
}
