// basin_bench's FLOP table: the lane kernel's achieved double-precision FLOP rate against the
// peak this core reaches in the same invocation.
//
// The operations are counted, not sampled: the kernel template of run/lane_kernel.hpp is
// instantiated here a second time over Counted, a one-lane number whose +, −, ×, ÷, fused
// multiply-add, √, |·|, comparisons, selections, loads and stores increment counters, and the
// runs go through the real lane driver with it (run_detail::integrate_runs_with), one lane at a
// time, so every attempt, rejection, settling-time trial and quiet step of every run is counted
// as the runs take them. A run's arithmetic is the same in any lane and width, so these are the
// useful operations of the same runs in 8 lanes; an idle lane's or a neighbour's extra work (a
// block some lane of the batch needs) is not counted. FLOPs: +, −, ×, ÷ and √ one each, a fused
// multiply-add two.
//
// The rate: those FLOPs over the time the 8-lane kernel calls take in integrate_runs (the
// time-stamp counter around each call, run_detail::time_lane_kernels), and over the whole
// integrate_runs (the driver, the monitor, the starts and ends of runs included). The peak: many
// independent accumulators of vector FMAs (8, 12 and 16 registers; the best), in the same rounds:
// the core's FMA throughput (2 per cycle of 8 doubles on a core with two 512-bit FMA pipes).
#include <x86intrin.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <xsimd/xsimd.hpp>

#include "bench_common.hpp"
#include "run/lanes.hpp"

namespace bench {

struct OpCounts {
  std::uint64_t add = 0, mul = 0, div = 0, fma = 0, sqrt = 0, cmp = 0, other = 0, mem = 0;
  std::uint64_t flops() const { return add + mul + div + sqrt + 2 * fma; }
};
namespace {
OpCounts g_ops;
std::uint64_t g_calls = 0;
}  // namespace

// The instrumented lane value (run/lane_kernel.hpp, kCustom).
struct Counted {
  double v = 0.0;
  Counted() = default;
  Counted(double x) : v(x) {}  // NOLINT: the kernel writes V(constant)
};
inline Counted operator+(Counted a, Counted b) {
  ++g_ops.add;
  return a.v + b.v;
}
inline Counted operator-(Counted a, Counted b) {
  ++g_ops.add;
  return a.v - b.v;
}
inline Counted operator*(Counted a, Counted b) {
  ++g_ops.mul;
  return a.v * b.v;
}
inline Counted operator/(Counted a, Counted b) {
  ++g_ops.div;
  return a.v / b.v;
}
inline Counted operator-(Counted a) {
  ++g_ops.other;
  return -a.v;
}
#define BENCH_COMPARE(op)                         \
  inline bool operator op(Counted a, Counted b) { \
    ++g_ops.cmp;                                  \
    return a.v op b.v;                            \
  }
BENCH_COMPARE(<)
BENCH_COMPARE(<=)
BENCH_COMPARE(>)
BENCH_COMPARE(>=)
BENCH_COMPARE(==)
BENCH_COMPARE(!=)
#undef BENCH_COMPARE
inline Counted lane_fma(Counted a, Counted b, Counted c) {
  ++g_ops.fma;
  return std::fma(a.v, b.v, c.v);
}
inline Counted lane_sqrt(Counted a) {
  ++g_ops.sqrt;
  return std::sqrt(a.v);
}
inline Counted lane_abs(Counted a) {
  ++g_ops.other;
  return std::fabs(a.v);
}
inline Counted lane_select(bool m, Counted a, Counted b) {
  ++g_ops.other;
  return m ? a : b;
}
inline Counted lane_load(Counted /*tag*/, const double* p) {
  ++g_ops.mem;
  return *p;
}
inline void lane_store(double* p, Counted v) {
  ++g_ops.mem;
  *p = v.v;
}

}  // namespace bench

#define BASIN_LANE_NS lanes_count
#include "run/lane_kernel.hpp"

namespace bench {

namespace {

namespace K = basin::lanes_count;
using basin::Law;
using basin::lanes::Kind;
using basin::lanes::Slots;
using basin::lanes::StepFn;

template <class S, class Tab>
void counted_step(Slots<1>& s) {
  ++g_calls;
  K::step_lanes<Counted, S, Tab, 1>(s);
}

// The counted kernels of the reference cases (principal axes); none for the other kinds.
StepFn<1> pick_counted(const Kind& k) {
  if (!k.principal) return nullptr;
  const auto pair = [&]<class S>() -> StepFn<1> {
    return k.pair == basin::lanes::Pair::dopri5 ? &counted_step<S, K::Dopri5Tableau>
                                                : &counted_step<S, K::Dop853Tableau>;
  };
  if (k.law == Law::full_state)
    return k.eccentric ? pair.template operator()<K::Spec<Law::full_state, true, true>>()
                       : pair.template operator()<K::Spec<Law::full_state, true, false>>();
  if (k.eccentric) return nullptr;
  if (k.law == Law::gyrostat)
    return pair.template operator()<K::Spec<Law::gyrostat, true, false>>();
  if (k.law == Law::quaternion_pd)
    return pair.template operator()<K::Spec<Law::quaternion_pd, true, false>>();
  return nullptr;
}

// Vector FMAs on `kAcc` independent accumulators of 8 (AVX-512) or 4 (AVX2) doubles: the
// throughput this core reaches; FLOP/s. Nothing but the FMAs is in the loop (an empty asm per
// accumulator, to keep them in registers, made the loop issue half as many), and the results
// are stored, so the compiler keeps every one.
template <int kAcc>
[[gnu::noinline]] __attribute__((target("avx512f"))) double fma_peak_avx512(long n, double* out) {
  __m512d acc[kAcc];
  for (int i = 0; i < kAcc; ++i) acc[i] = _mm512_set1_pd(1.0 + 1e-3 * i);
  const __m512d a = _mm512_set1_pd(0.999999), b = _mm512_set1_pd(1e-7);
  const auto t0 = std::chrono::steady_clock::now();
  for (long it = 0; it < n; ++it)
    _Pragma("GCC unroll 16") for (int i = 0; i < kAcc; ++i) acc[i] = _mm512_fmadd_pd(acc[i], a, b);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int i = 0; i < kAcc; ++i) _mm512_storeu_pd(out + 8 * i, acc[i]);
  return 2.0 * 8.0 * kAcc * static_cast<double>(n) / sec;
}
template <int kAcc>
[[gnu::noinline]] __attribute__((target("avx2,fma"))) double fma_peak_avx2(long n, double* out) {
  __m256d acc[kAcc];
  for (int i = 0; i < kAcc; ++i) acc[i] = _mm256_set1_pd(1.0 + 1e-3 * i);
  const __m256d a = _mm256_set1_pd(0.999999), b = _mm256_set1_pd(1e-7);
  const auto t0 = std::chrono::steady_clock::now();
  for (long it = 0; it < n; ++it)
    _Pragma("GCC unroll 16") for (int i = 0; i < kAcc; ++i) acc[i] = _mm256_fmadd_pd(acc[i], a, b);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (int i = 0; i < kAcc; ++i) _mm256_storeu_pd(out + 4 * i, acc[i]);
  return 2.0 * 4.0 * kAcc * static_cast<double>(n) / sec;
}

// The best of 8, 12 and 16 accumulators, about 0.1 s each.
double fma_peak(int width) {
  constexpr long n = 10000000;
  static double out[8 * 16];
  if (width >= 8)
    return std::max(
        {fma_peak_avx512<8>(n, out), fma_peak_avx512<12>(n, out), fma_peak_avx512<16>(n, out)});
  if (width >= 4)
    return std::max(
        {fma_peak_avx2<8>(n, out), fma_peak_avx2<12>(n, out), fma_peak_avx2<16>(n, out)});
  return 0.0;
}

// Time-stamp-counter ticks per second, against the steady clock.
double tsc_hz() {
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t c0 = __rdtsc();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::uint64_t c1 = __rdtsc();
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return static_cast<double>(c1 - c0) / sec;
}

struct FlopCase {
  std::string name;
  std::vector<basin::RunInput> in;
  OpCounts ops;
  std::uint64_t calls = 0;
  double kernel_sec = 1e300, wall_sec = 1e300;
};

}  // namespace

void flops_table(int runs, int repeat, std::uint64_t seed) {
  const int width = basin::lane_width();
  const std::vector<State> xs = kind_states(static_cast<std::size_t>(runs), seed);
  std::vector<FlopCase> cases;
  const auto add_case = [&](const std::string& name, const auto& make) {
    FlopCase c;
    c.name = name;
    for (const State& x0 : xs) c.in.push_back(make(x0));
    cases.push_back(std::move(c));
  };
  for (const basin::Method m : {basin::Method::auto_, basin::Method::dopri5})
    add_case(std::string("ideal, ") + basin::method_name(m), [m](const State& x0) {
      basin::RunInput in = nominal_input();
      in.x0 = x0;
      for (std::size_t i = 9; i < 12; ++i) in.x0[i] = 0.0;
      in.integrator.method = m;
      return in;
    });
  for (const KindCase& k : loop_kinds())
    if (std::string(k.name) != "saturated") add_case(k.name, k.make);

  // The counts, one lane at a time through the driver.
  for (FlopCase& c : cases) {
    g_ops = {};
    g_calls = 0;
    std::vector<basin::RunResult> out(c.in.size());
    if (!basin::run_detail::integrate_runs_with(c.in, out, &pick_counted)) {
      std::printf("flops: %s has no counted kernel\n", c.name.c_str());
      continue;
    }
    c.ops = g_ops;
    c.calls = g_calls;
  }
  // The peak and the kernels' times, in interleaved rounds.
  const double hz = tsc_hz();
  double peak = 0.0;
  for (int r = 0; r < repeat; ++r) {
    peak = std::max(peak, fma_peak(width));
    for (FlopCase& c : cases) {
      std::vector<basin::RunResult> out(c.in.size());
      basin::run_detail::time_lane_kernels(true);
      const auto t0 = std::chrono::steady_clock::now();
      basin::integrate_runs(c.in, out, width);
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double kernel = static_cast<double>(basin::run_detail::lane_kernel_ticks()) / hz;
      basin::run_detail::time_lane_kernels(false);
      if (wall < c.wall_sec) {
        c.wall_sec = wall;
        c.kernel_sec = kernel;
      }
    }
  }
  std::printf(
      "\nFLOP rate of the lane kernel (%s, %d lanes), %d runs per case: FLOPs counted through "
      "the same kernel\ntemplate (+ - * / sqrt: 1, fma: 2); peak = vector FMAs on independent "
      "accumulators, %.1f GFLOP/s;\nbest of %d interleaved rounds\n",
      basin::lane_isa().c_str(), width, runs, peak * 1e-9, repeat);
  std::printf("| %-22s | %9s | %9s | %7s | %9s | %9s | %7s | %7s |\n", "case", "FLOP/call",
              "kFLOP/run", "fma %", "kernel GF", "whole GF", "kernel", "whole");
  std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
  for (const FlopCase& c : cases) {
    if (c.calls == 0) continue;
    const double flops = static_cast<double>(c.ops.flops());
    const double kernel_gf = flops / c.kernel_sec * 1e-9, whole_gf = flops / c.wall_sec * 1e-9;
    std::printf("| %-22s | %9.0f | %9.1f | %6.1f%% | %9.1f | %9.1f | %6.1f%% | %6.1f%% |\n",
                c.name.c_str(), flops / static_cast<double>(c.calls),
                flops / static_cast<double>(c.in.size()) * 1e-3,
                100.0 * 2.0 * static_cast<double>(c.ops.fma) / flops, kernel_gf, whole_gf,
                100.0 * kernel_gf * 1e9 / peak, 100.0 * whole_gf * 1e9 / peak);
  }
  const FlopCase& ideal = cases.front();
  const double n = static_cast<double>(ideal.calls);
  const auto per = [n](std::uint64_t v) { return static_cast<double>(v) / n; };
  std::printf(
      "\nFLOP/call = FLOPs per lane-step (one lane's kernel call); kernel GF = the counted FLOPs "
      "over the\ntime in the %d-lane kernel calls; whole GF = over all of integrate_runs; the "
      "last two columns are\nthose against the peak. Per lane-step of '%s': %.0f add/sub, %.0f "
      "mul, %.0f fma, %.1f div, %.1f sqrt;\n%.0f compares, %.0f other (select, abs, neg), %.0f "
      "loads and stores.\n",
      width, ideal.name.c_str(), per(ideal.ops.add), per(ideal.ops.mul), per(ideal.ops.fma),
      per(ideal.ops.div), per(ideal.ops.sqrt), per(ideal.ops.cmp), per(ideal.ops.other),
      per(ideal.ops.mem));
  std::fflush(stdout);
}

}  // namespace bench
