// The lane kernels for AVX-512 (8 lanes). Compiled with -mavx512f -ffp-contract=off
// (CMakeLists.txt); run/lane_kernel.hpp says why nothing else may live here.
#include <xsimd/xsimd.hpp>

#include "run/lane_arch.hpp"

namespace basin::lanes {

StepFn<8> step_fn_avx512(const Kind& k) {
  return step_fn_for<xsimd::batch<double, xsimd::avx512f>, 8>(k);
}

}  // namespace basin::lanes
