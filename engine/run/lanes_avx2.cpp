// The lane kernels for AVX2 (4 lanes). Compiled with -mavx2 -ffp-contract=off (CMakeLists.txt);
// run/lane_kernel.hpp says why nothing else may live here.
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"

namespace basin::lanes {

StepFn<4> step_fn_avx2(const Kind& k) {
  return step_fn_for<xsimd::batch<double, xsimd::avx2>, 4>(k);
}

}  // namespace basin::lanes
