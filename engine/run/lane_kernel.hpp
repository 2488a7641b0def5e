// The arithmetic of runs integrated in SIMD lanes (run/lanes.hpp): one attempted step of an
// embedded Runge–Kutta pair for W runs at once, each lane with its own state, step size,
// constants, perturbations and tolerances, and the quantities the monitor needs at the step's
// end. The loop (law, wheels, orbit) is fixed per kernel (Spec); the perturbations — actuator
// limits, external torques, a held torque of sampled-data control — are per-lane data, each
// computed when some lane of the batch has it and taken by every lane by its own flag.
//
// Everything is a template over the lane value V: `double` (one run, the scalar path of
// integrate_run and of basin replay) or an xsimd batch of W doubles (the runner's path). Only
// IEEE-754 operations that are exactly rounded in every instruction set appear — +, −, ×, ÷,
// √, fused multiply-add, |·|, comparisons and selections — at the same places for every V, and
// the engine is built with -ffp-contract=off (the compiler fuses nothing on its own), so a
// lane's result depends on nothing but its own inputs: a run gives the same bits in any lane of
// any batch, at any width, and alone. The fused multiply-adds are the hardware's (AVX-512,
// AVX2 with FMA3, or a scalar unit with FMA) or, on a CPU without FMA, libm's fma, which is
// exactly rounded too. There is no other libm call (the step-size controller's fractional
// powers are square roots and a polynomial; sin and cos of orbit angles are lane_sincos).
//
// The kernels are compiled once per instruction set (lanes_avx512.cpp, lanes_avx2.cpp,
// lanes_fma.cpp, lanes_base.cpp), each unit with its own -m flags. So that no unit's copy of a
// function can stand in for another's at link time, everything here lives in the namespace
// basin::BASIN_LANE_NS, which each unit names for itself before including this header (the
// default, lanes_base, is the baseline's; lanes.cpp uses it for a run's first derivative).
#pragma once

#include <immintrin.h>

#include <array>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <utility>

#include "model/keywords.hpp"
#include "run/dop853_tableau.hpp"
#include "run/lane_arch.hpp"
#include "run/lane_slots.hpp"
#include "run/monitor_arith.hpp"

#ifndef BASIN_LANE_NS
#define BASIN_LANE_NS lanes_base
#endif

namespace basin::BASIN_LANE_NS {

using lanes::Slots;

// This unit's tag for the shared monitor arithmetic (run/monitor_arith.hpp).
struct Unit {};

// ---- Lane math ---------------------------------------------------------------------------

template <class V>
inline constexpr bool kScalar = std::is_same_v<V, double>;
// A one-lane value type of its own, which brings its operations (found by argument-dependent
// lookup: lane_fma, lane_sqrt, lane_abs, lane_select, lane_load, lane_store; its comparisons
// give bool): the benchmark's instrumented number, which counts the kernel's operations
// (bench/bench_flops.cpp).
template <class V>
inline constexpr bool kCustom = requires(const V& v) {
  lane_fma(v, v, v);
};

// The number of lanes in one V.
template <class V>
constexpr std::size_t width_of() {
  if constexpr (kScalar<V> || kCustom<V>)
    return 1;
  else
    return V::size;
}

// a·b + c and a·b − c, rounded once: the FMA instruction of the unit, or libm's fma for a
// scalar kernel compiled without -mfma (exactly rounded as well, so every kernel agrees).
template <class V>
[[gnu::always_inline]] inline V vfma(const V& a, const V& b, const V& c) {
  if constexpr (kScalar<V>)
    return __builtin_fma(a, b, c);
  else if constexpr (kCustom<V>)
    return lane_fma(a, b, c);
  else if constexpr (V::size == 8)
    return V(_mm512_fmadd_pd(a, b, c));
  else if constexpr (V::size == 4)
    return V(_mm256_fmadd_pd(a, b, c));
  else
    static_assert(V::size == 8 || V::size == 4, "lane kernels: AVX-512, AVX2+FMA or scalar");
}
template <class V>
[[gnu::always_inline]] inline V vfms(const V& a, const V& b, const V& c) {
  return vfma(a, b, V(-c));
}

template <class V>
[[gnu::always_inline]] inline V vload(const double* p) {
  if constexpr (kScalar<V>)
    return *p;
  else if constexpr (kCustom<V>)
    return lane_load(V(), p);  // V() only picks the overload
  else
    return V::load_unaligned(p);
}
template <class V>
[[gnu::always_inline]] inline void vstore(double* p, const V& v) {
  if constexpr (kScalar<V>)
    *p = v;
  else if constexpr (kCustom<V>)
    lane_store(p, v);
  else
    v.store_unaligned(p);
}
template <class V, class M>
[[gnu::always_inline]] inline V vselect(const M& mask, const V& a, const V& b) {
  if constexpr (kScalar<V>)
    return mask ? a : b;
  else if constexpr (kCustom<V>)
    return lane_select(mask, a, b);
  else
    return xsimd::select(mask, a, b);
}
// std::max(a, b) and std::min(a, b), NaN cases included: (a < b) ? b : a and (b < a) ? b : a.
template <class V>
[[gnu::always_inline]] inline V vmax(const V& a, const V& b) {
  return vselect<V>(a < b, b, a);
}
template <class V>
[[gnu::always_inline]] inline V vmin(const V& a, const V& b) {
  return vselect<V>(b < a, b, a);
}
template <class V>
[[gnu::always_inline]] inline V vsqrt(const V& a) {
  if constexpr (kScalar<V>)
    return __builtin_sqrt(a);
  else if constexpr (kCustom<V>)
    return lane_sqrt(a);
  else
    return xsimd::sqrt(a);
}
template <class V>
[[gnu::always_inline]] inline V vabs(const V& a) {
  if constexpr (kScalar<V>)
    return __builtin_fabs(a);
  else if constexpr (kCustom<V>)
    return lane_abs(a);
  else
    return xsimd::abs(a);
}
// True when the mask holds in any lane.
template <class M>
[[gnu::always_inline]] inline bool any_of(const M& mask) {
  if constexpr (std::is_same_v<M, bool>)
    return mask;
  else
    return xsimd::any(mask);
}

// True where v is finite, false where it is ±∞ or NaN (v − v is 0 exactly for every finite v).
template <class V>
[[gnu::always_inline]] inline auto is_finite(const V& v) {
  return (v - v) == V(0.0);
}
// 1 where v is finite, 0 where it is ±∞ or NaN.
template <class V>
[[gnu::always_inline]] inline V finite01(const V& v) {
  return vselect<V>(is_finite(v), V(1.0), V(0.0));
}

// x^(−1/P) for x > 0, to about 1e-3 × |ln x| relative: x^(1/P) as the product of the x^(2^−k)
// (k successive square roots) over the binary digits k ≤ 10 of 1/P. The step-size controller
// needs only a few digits, and square roots are exactly rounded everywhere, which libm's pow is
// not.
template <int P>
constexpr unsigned root_digits() {
  unsigned bits = 0;
  // 1/P in binary, 10 digits: digit k is floor(2^k / P) mod 2.
  for (int k = 1; k <= 10; ++k)
    if (((1 << k) / P) % 2 == 1) bits |= 1u << k;
  return bits;
}
template <int P, class V>
[[gnu::always_inline]] inline V inv_root(const V& x) {
  constexpr unsigned bits = root_digits<P>();
  V s = x, prod(1.0);
  [&]<int... K>(std::integer_sequence<int, K...>) __attribute__((always_inline)) {
    (([&]() __attribute__((always_inline)) {
       constexpr int k = K + 1;
       if constexpr ((bits >> k) != 0) {  // digits left: one more square root
         s = vsqrt(s);
         if constexpr (((bits >> k) & 1u) != 0) prod = prod * s;
       }
     }()),
     ...);
  }
  (std::make_integer_sequence<int, 10>{});
  return V(1.0) / prod;
}

// The growth factor's root x^(−1/P) on the range the controller uses it, x ∈ [5^−P, 0.5] (the
// accepted errors below 0.5, clamped below at 5^−P as odeint does): for P = 8 three square roots
// exactly; for P = 5 (dopri5) s = x^(1/8) by three square roots, then x^(1/5) = s · s^(3/5) with
// s^(3/5) by a degree-5 polynomial fitted on s ∈ [5^(−5/8), 0.5^(1/8)] (relative error below
// 7.2e-6 there; python3: numpy Chebyshev fit, degree 5), five square roots fewer than
// inv_root<5>.
template <int P, class V>
[[gnu::always_inline]] inline V grow_root(const V& x) {
  const V s = vsqrt(vsqrt(vsqrt(x)));
  if constexpr (P == 8) {
    return V(1.0) / s;
  } else {
    static_assert(P == 5, "grow_root: orders 5 and 8 (dopri5, dop853)");
    V poly = vfma(s, V(0.19621404846071627), V(-0.8055997361172975));
    poly = vfma(s, poly, V(1.4208129011920532));
    poly = vfma(s, poly, V(-1.485897620652272));
    poly = vfma(s, poly, V(1.5534664156476157));
    poly = vfma(s, poly, V(0.12111531947173948));
    return V(1.0) / (s * poly);
  }
}

// ---- Vectors of lanes ----------------------------------------------------------------------

template <class V>
struct V3 {
  V x, y, z;
};
template <class V>
[[gnu::always_inline]] inline V3<V> operator+(const V3<V>& a, const V3<V>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class V>
[[gnu::always_inline]] inline V3<V> operator-(const V3<V>& a, const V3<V>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class V>
[[gnu::always_inline]] inline V3<V> operator*(const V& s, const V3<V>& a) {
  return {s * a.x, s * a.y, s * a.z};
}
// s·a + c, componentwise fused.
template <class V>
[[gnu::always_inline]] inline V3<V> fma3(const V& s, const V3<V>& a, const V3<V>& c) {
  return {vfma(s, a.x, c.x), vfma(s, a.y, c.y), vfma(s, a.z, c.z)};
}
// d ⊙ a + c, componentwise fused.
template <class V>
[[gnu::always_inline]] inline V3<V> fma3(const V3<V>& d, const V3<V>& a, const V3<V>& c) {
  return {vfma(d.x, a.x, c.x), vfma(d.y, a.y, c.y), vfma(d.z, a.z, c.z)};
}
// a×b, each component one product and one fused multiply-subtract.
template <class V>
[[gnu::always_inline]] inline V3<V> cross(const V3<V>& a, const V3<V>& b) {
  return {vfms(a.y, b.z, a.z * b.y), vfms(a.z, b.x, a.x * b.z), vfms(a.x, b.y, a.y * b.x)};
}
template <class V>
[[gnu::always_inline]] inline V dot(const V3<V>& a, const V3<V>& b) {
  return vfma(a.z, b.z, vfma(a.y, b.y, a.x * b.x));
}

// A 3×3 matrix of lanes, row-major, or its diagonal only (kPrincipal).
template <class V, bool kPrincipal>
struct M3 {
  V a[9];
  [[gnu::always_inline]] V3<V> operator*(const V3<V>& v) const {
    if constexpr (kPrincipal)
      return {a[0] * v.x, a[4] * v.y, a[8] * v.z};
    else
      return {vfma(a[2], v.z, vfma(a[1], v.y, a[0] * v.x)),
              vfma(a[5], v.z, vfma(a[4], v.y, a[3] * v.x)),
              vfma(a[8], v.z, vfma(a[7], v.y, a[6] * v.x))};
  }
};

template <class V, std::size_t W>
[[gnu::always_inline]] inline V3<V> load3(const double (&p)[3][W], std::size_t lane) {
  return {vload<V>(&p[0][lane]), vload<V>(&p[1][lane]), vload<V>(&p[2][lane])};
}
template <class V, bool kPrincipal, std::size_t W>
[[gnu::always_inline]] inline M3<V, kPrincipal> load33(const double (&p)[9][W], std::size_t lane) {
  M3<V, kPrincipal> m;
  _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) m.a[i] =
      (kPrincipal && i % 4 != 0) ? V(0.0) : vload<V>(&p[i][lane]);
  return m;
}

// 1.5·2^52: (v + kRound) − kRound is v rounded to the nearest integer (ties to even), exactly,
// for |v| < 2^51.
inline constexpr double kRound = 6755399441055744.0;

// True where the integer k (a double) is odd.
template <class V>
[[gnu::always_inline]] inline auto is_odd(const V& k) {
  const V h = k * V(0.5);
  return h != (h + V(kRound)) - V(kRound);
}

// sin x and cos x, for |x| below about 1e6 (orbit angles), with exactly rounded operations only:
// x = q·π/2 + r, q the integer nearest x·2/π, r reduced by three parts of π/2 (fdlibm's pio2_1,
// pio2_2, pio2_3; each q·part is exact for |q| < 2^20, and fused into the subtraction), and on
// |r| ≤ π/4 the polynomials of fdlibm's __kernel_sin and __kernel_cos. The quadrant q mod 4 is
// read off the fraction of q/4 (0, 1/4, ±1/2, −1/4). Accurate to about an ulp; libm's sin and cos
// are not the same on every machine, and not vectorised.
template <class V>
[[gnu::always_inline]] inline void lane_sincos(const V& x, V& sin_x, V& cos_x) {
  constexpr double kTwoOverPi = 6.36619772367581382433e-01;
  constexpr double kPio2_1 = 1.57079632673412561417e+00;
  constexpr double kPio2_2 = 6.07710050650619224932e-11;
  constexpr double kPio2_3 = 2.02226624879595063154e-21;
  const V q = (x * V(kTwoOverPi) + V(kRound)) - V(kRound);
  V r = vfma(-q, V(kPio2_1), x);
  r = vfma(-q, V(kPio2_2), r);
  r = vfma(-q, V(kPio2_3), r);
  const V z = r * r;
  V ps = vfma(z, V(1.58969099521155010221e-10), V(-2.50507602534068634195e-08));
  ps = vfma(z, ps, V(2.75573137070700676789e-06));
  ps = vfma(z, ps, V(-1.98412698298579493134e-04));
  ps = vfma(z, ps, V(8.33333333332248946124e-03));
  ps = vfma(z, ps, V(-1.66666666666666324348e-01));
  const V s = vfma(z * r, ps, r);  // r + r³ S(z)
  V pc = vfma(z, V(-1.13596475577881948265e-11), V(2.08757232129817482790e-09));
  pc = vfma(z, pc, V(-2.75573143513906633035e-07));
  pc = vfma(z, pc, V(2.48015872894767294178e-05));
  pc = vfma(z, pc, V(-1.38888888888741095749e-03));
  pc = vfma(z, pc, V(4.16666666666666019037e-02));
  const V c = vfma(z, vfma(z, pc, V(-0.5)), V(1.0));  // 1 − z/2 + z² C(z)
  const V q4 = q * V(0.25);
  const V f = q4 - ((q4 + V(kRound)) - V(kRound));  // q ≡ 0, 1, 2, 3 (mod 4): 0, 1/4, ±1/2, −1/4
  const V af = vabs(f);
  const auto swap = af == V(0.25);
  const auto half = af == V(0.5);
  const V ss = vselect<V>(swap, c, s), cc = vselect<V>(swap, s, c);
  sin_x = vselect<V>(half || f == V(-0.25), -ss, ss);
  cos_x = vselect<V>(half || f == V(0.25), -cc, cc);
}

// ---- The closed loop ---------------------------------------------------------------------

// The loop a kernel integrates, fixed at compile time: the law (the gyrostat law with its
// wheels), principal-axes inertia (Θ and Θ⁻¹ diagonal, or J = Θ* − I for a gyrostat), and an
// eccentric orbit. The state: ω1, α, β, then H (wheels), then ν (eccentric), kN components.
template <Law kLaw_, bool kPrincipal_, bool kEccentric_>
struct Spec {
  static constexpr Law kLaw = kLaw_;
  static constexpr bool kPrincipal = kPrincipal_;
  static constexpr bool kEccentric = kEccentric_;
  static constexpr bool kWheels = kLaw_ == Law::gyrostat;
  static constexpr std::size_t kH = 9;                  // H, with wheels
  static constexpr std::size_t kNu = kWheels ? 12 : 9;  // ν, on an eccentric orbit
  static constexpr std::size_t kN = 9 + (kWheels ? 3 : 0) + (kEccentric ? 1 : 0);
};

template <class V>
struct V3Masked {
  V3<V> v;
  V flag;  // 1 where a limit acted
};

// The constants of the loops in the lanes, loaded once per step; the perturbations' parameters
// are read from the slots where a feature is in use.
template <class V, class S, std::size_t W>
struct Loop {
  static constexpr bool kPrincipal = S::kPrincipal;
  const Slots<W>& s;
  std::size_t lane;
  unsigned features;
  M3<V, kPrincipal> theta, j_inv, J;
  V w0, w0sq, plus_3w0sq, lambda, kd;
  V3<V> p, q, m, n, gyro;

  [[gnu::always_inline]] Loop(const Slots<W>& slots, std::size_t l)
      : s(slots),
        lane(l),
        features(slots.features),
        theta(load33<V, kPrincipal>(s.theta, l)),
        j_inv(load33<V, kPrincipal>(s.j_inv, l)),
        J(load33<V, kPrincipal>(s.J, l)),
        w0(vload<V>(&s.w0[l])),
        w0sq(vload<V>(&s.w0sq[l])),
        plus_3w0sq(vload<V>(&s.plus_3w0sq[l])),
        lambda(vload<V>(&s.lambda[l])),
        kd(vload<V>(&s.kd[l])),
        p(load3<V>(s.p, l)),
        q(load3<V>(s.q, l)),
        m(load3<V>(s.m, l)),
        n(load3<V>(s.n, l)),
        gyro(kPrincipal ? load3<V>(s.gyro, l) : V3<V>{V(0.0), V(0.0), V(0.0)}) {}

  [[gnu::always_inline]] V at(const double (&p_)[W]) const { return vload<V>(&p_[lane]); }
  [[gnu::always_inline]] auto on(const double (&p_)[W]) const { return at(p_) != V(0.0); }

  // The law's torque M (dynamics/closed_loop.hpp, law_torque) at the measured ω1, α, β, H: the
  // seed's common terms −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β = α×p + β×q and the law's own; the
  // quaternion PD law's is all its own (dynamics/laws/quaternion_pd.hpp).
  [[gnu::always_inline]] V3<V> law_torque(const V3<V>& w1, const V3<V>& a, const V3<V>& b,
                                          const V3<V>& H) const {
    constexpr Law kLaw = S::kLaw;
    if constexpr (kLaw == Law::quaternion_pd) {
      return pd_torque(w1, a, b);
    } else {
      V3<V> M = cross(a, p) + cross(b, q);  // the products fused inside each cross product
      if constexpr (kLaw == Law::full_state) {
        M = fma3(V(-kd), w1, M);  // (1.4): −kd ω1
      } else if constexpr (kLaw == Law::rate_free) {
        M = fma3(kd, cross(b, cross(b, w1)), M);  // (1.21): kd β×β', β' = β×ω1
      } else {
        static_assert(kLaw == Law::gyrostat, "lane kernels: laws (1.4), (1.21), (2.5), PD");
        // (2.5): −kd ω1 − ω0 I(β×ω1) + ω0 β×H
        M = fma3(V(-kd), w1, M);
        M = fma3(load3<V>(s.minus_w0_I, lane), cross(b, w1), M);
        M = fma3(w0, cross(b, H), M);
      }
      return M;
    }
  }

  // M = 2 kp sgn(q0) q_v − kd ω1 + ω×Θ̂ω − 3ω0² α×Θ̂α, ω = ω1 + ω0 β, (q0, q_v) the unit
  // quaternion of R = [α β α×β][n m n×m]ᵀ, from R as Eigen's Quaternion(Matrix3) takes it (the
  // trace branch, else the largest diagonal element), with selections instead of branches.
  // Out of line, as the limits and external torques below: inlined into every stage of every
  // kernel they made the kernel units take minutes to compile.
  [[gnu::noinline]] V3<V> pd_torque(const V3<V>& w1, const V3<V>& a, const V3<V>& b) const {
    const V3<V> c = cross(a, b), l = load3<V>(s.l, lane);
    // R_ij = a_i n_j + b_i m_j + c_i l_j.
    const auto R = [&](const V& ai, const V& bi, const V& ci, const V& nj, const V& mj, const V& lj)
        __attribute__((always_inline)) {
      return vfma(ai, nj, vfma(bi, mj, ci * lj));
    };
    const V r00 = R(a.x, b.x, c.x, n.x, m.x, l.x), r01 = R(a.x, b.x, c.x, n.y, m.y, l.y),
            r02 = R(a.x, b.x, c.x, n.z, m.z, l.z);
    const V r10 = R(a.y, b.y, c.y, n.x, m.x, l.x), r11 = R(a.y, b.y, c.y, n.y, m.y, l.y),
            r12 = R(a.y, b.y, c.y, n.z, m.z, l.z);
    const V r20 = R(a.z, b.z, c.z, n.x, m.x, l.x), r21 = R(a.z, b.z, c.z, n.y, m.y, l.y),
            r22 = R(a.z, b.z, c.z, n.z, m.z, l.z);
    const V one(1.0), half(0.5);
    const V tr = (r00 + r11) + r22;
    const auto by_trace = tr > V(0.0);
    const auto i1 = r11 > r00;
    const auto i2 = r22 > vselect<V>(i1, r11, r00);  // i = 2, else i = 1 where i1, else i = 0
    const auto i1_only = i1 && !i2;
    const auto i0 = !i1 && !i2;
    // The argument of the square root: 1 + tr, or 1 + R_ii − R_jj − R_kk.
    const V arg = vselect<V>(
        by_trace, tr + one,
        vselect<V>(i0, ((r00 - r11) - r22) + one,
                   vselect<V>(i1_only, ((r11 - r22) - r00) + one, ((r22 - r00) - r11) + one)));
    const V root = vsqrt(arg);
    const V big = half * root, f = half / root;
    // The trace branch: w = ½√(1 + tr), v = (R21 − R12, R02 − R20, R10 − R01) f.
    const V d0 = r21 - r12, d1 = r02 - r20, d2 = r10 - r01;
    const V s01 = r10 + r01, s02 = r20 + r02, s12 = r21 + r12;
    const V qw = vselect<V>(by_trace, big, (vselect<V>(i0, d0, vselect<V>(i1_only, d1, d2))) * f);
    const V qx =
        vselect<V>(by_trace, d0 * f, vselect<V>(i0, big, (vselect<V>(i1_only, s01, s02)) * f));
    const V qy =
        vselect<V>(by_trace, d1 * f, vselect<V>(i1_only, big, (vselect<V>(i0, s01, s12)) * f));
    const V qz = vselect<V>(by_trace, d2 * f,
                            vselect<V>(!i0 && !i1_only, big, (vselect<V>(i0, s02, s12)) * f));
    const V gain = vselect<V>(qw >= V(0.0), vload<V>(&s.two_kp[lane]), -vload<V>(&s.two_kp[lane]));
    const M3<V, false> model = load33<V, false>(s.model_theta, lane);
    const V3<V> w = fma3(w0, b, w1);
    V3<V> M{gain * qx, gain * qy, gain * qz};
    M = fma3(V(-kd), w1, M);
    M = M + cross(w, model * w);
    return fma3(V(-plus_3w0sq), cross(a, model * a), M);
  }

  // The actuator limits that depend on the torque alone (perturb/actuator.hpp, in its order):
  // per axis, of the norm, per wheel motor, each where the lane has it.
  [[gnu::noinline]] V3Masked<V> limit_torque(V3<V> M) const {
    V acted(0.0);
    const auto clip = [&](const double(&flag)[W], const double(&limit)[W])
        __attribute__((always_inline)) {
      const auto lane_on = on(flag);
      const V lim = at(limit);
      V* c[3] = {&M.x, &M.y, &M.z};
      for (V* ci : c) {
        const auto over = lane_on && vabs(*ci) > lim;
        *ci = vselect<V>(over, vselect<V>(*ci < V(0.0), -lim, lim), *ci);
        acted = vselect<V>(over, V(1.0), acted);
      }
    };
    clip(s.on_axis_limit, s.axis_limit);
    {
      const V norm = vsqrt(dot(M, M)), lim = at(s.norm_limit);
      const auto over = on(s.on_norm_limit) && norm > lim;
      const V scale = lim / norm;
      M = {vselect<V>(over, M.x * scale, M.x), vselect<V>(over, M.y * scale, M.y),
           vselect<V>(over, M.z * scale, M.z)};
      acted = vselect<V>(over, V(1.0), acted);
    }
    clip(s.on_wheel_limit, s.wheel_limit);
    return {M, acted};
  }

  // The wheel momentum limit: the motor torque −M_i that would speed wheel i up falls linearly
  // to zero over the last kMomentumRamp of the range (perturb/actuator.hpp).
  [[gnu::noinline]] V3Masked<V> limit_momentum(V3<V> M, const V3<V>& H) const {
    V acted(0.0);
    const auto lane_on = on(s.on_momentum_limit);
    const V h_max = at(s.momentum_limit), ramp = at(s.momentum_ramp);
    const auto limit = [&](V & Mi, const V& Hi) __attribute__((always_inline)) {
      const V room = (h_max - vabs(Hi)) / ramp;
      const auto act = lane_on && !((-Mi) * Hi <= V(0.0)) && !(room >= V(1.0));
      Mi = vselect<V>(act, Mi * vmax(V(0.0), room), Mi);
      acted = vselect<V>(act, V(1.0), acted);
    };
    limit(M.x, H.x);
    limit(M.y, H.y);
    limit(M.z, H.z);
    return {M, acted};
  }

  // The torque the actuators apply at a state: the law's (through the torque limits) or the
  // held one, then the momentum limit; with the limits that acted.
  struct Applied {
    V3<V> M;
    V torque_limited, momentum_limited;
  };
  [[gnu::always_inline]] Applied applied_torque(const V3<V>& w1, const V3<V>& a, const V3<V>& b,
                                                const V3<V>& H) const {
    Applied r{{V(0.0), V(0.0), V(0.0)}, V(0.0), V(0.0)};
    if (features & lanes::kLawTorque) {
      r.M = law_torque(w1, a, b, H);
      if (features & lanes::kTorqueLimits) {
        const V3Masked<V> lim = limit_torque(r.M);
        r.M = lim.v;
        r.torque_limited = lim.flag;
      }
    }
    if (features & lanes::kHeldTorque) {
      const auto held = on(s.held_on);
      const V3<V> Mh = load3<V>(s.held, lane);
      r.M = {vselect<V>(held, Mh.x, r.M.x), vselect<V>(held, Mh.y, r.M.y),
             vselect<V>(held, Mh.z, r.M.z)};
      r.torque_limited = vselect<V>(held, at(s.held_limited), r.torque_limited);
    }
    if constexpr (S::kWheels) {
      if (features & lanes::kMomentumLimit) {
        const V3Masked<V> lim = limit_momentum(r.M, H);
        r.M = lim.v;
        r.momentum_limited = lim.flag;
      }
    }
    return r;
  }

  // The external torque at time t (dynamics/closed_loop.hpp, plant_rhs: the perturbations'
  // add_external_torque), added to r where the lane has one; u is the orbit's angle.
  [[gnu::always_inline]] void add_external(V3<V>& r, const V3<V>& a, const V3<V>& b, const V& t,
                                           const V& nu) const {
    if (features & (lanes::kConstTorque | lanes::kPeriodicTorque))
      add_external_torque(r, a, b, t, nu);
  }
  [[gnu::noinline]] void add_external_torque(V3<V>& r, const V3<V>& a, const V3<V>& b, const V& t,
                                             const V& nu) const {
    V3<V> T{V(0.0), V(0.0), V(0.0)};
    if (features & lanes::kConstTorque) {
      // body + T_x (β×α) + T_y β + T_z α (perturb/disturbance.hpp).
      const V3<V> o = load3<V>(s.torque_orbital, lane);
      const V3<V> c =
          fma3(o.z, a, fma3(o.y, b, fma3(o.x, cross(b, a), load3<V>(s.torque_body, lane))));
      const auto lane_on = on(s.on_const_torque);
      T = {vselect<V>(lane_on, c.x, T.x), vselect<V>(lane_on, c.y, T.y),
           vselect<V>(lane_on, c.z, T.z)};
    }
    if (features & lanes::kPeriodicTorque) {
      // amplitude_i cos(u + phase_i), u = ν (eccentric) or ν0 + ω0 t.
      V u;
      if constexpr (S::kEccentric)
        u = nu;
      else
        u = vfma(w0, t, at(s.nu0));
      const V3<V> A = load3<V>(s.periodic_amplitude, lane), P = load3<V>(s.periodic_phase, lane);
      V sx, cx, sy, cy, sz, cz;
      lane_sincos(u + P.x, sx, cx);
      lane_sincos(u + P.y, sy, cy);
      lane_sincos(u + P.z, sz, cz);
      const auto lane_on = on(s.on_periodic);
      T = {vselect<V>(lane_on, vfma(A.x, cx, T.x), T.x),
           vselect<V>(lane_on, vfma(A.y, cy, T.y), T.y),
           vselect<V>(lane_on, vfma(A.z, cz, T.z), T.z)};
    }
    const auto lane_on = on(s.on_external);
    r = {vselect<V>(lane_on, r.x + T.x, r.x), vselect<V>(lane_on, r.y + T.y, r.y),
         vselect<V>(lane_on, r.z + T.z, r.z)};
  }

  // dx/dt at (t, x) (dynamics/closed_loop.hpp, plant_rhs): Θω1' = M − ω×(Θω + H) + 3ω0² α×Θα
  // − ω0Θ(β×ω1) (+ the external torque), α' = α×ω1, β' = β×ω1, and with wheels
  // H' = −M − I ω' (ω' the body's absolute angular acceleration); on an eccentric orbit ν' and
  // ν'' of the true anomaly and 3μ/r³ in place of ω0 and 3ω0². `torque`, if given, receives the
  // applied torque at x and the limits acting there. The time is t + c·dt (a stage's).
  [[gnu::always_inline]] void rhs(const V& t0, double c, const V& dt, const V* x, V* dx,
                                  Applied* torque = nullptr) const {
    const V3<V> w1{x[0], x[1], x[2]}, a{x[3], x[4], x[5]}, b{x[6], x[7], x[8]};
    V3<V> H{V(0.0), V(0.0), V(0.0)};
    if constexpr (S::kWheels) H = {x[S::kH], x[S::kH + 1], x[S::kH + 2]};
    const Applied applied = applied_torque(w1, a, b, H);
    const V3<V>& M = applied.M;
    if (torque != nullptr) *torque = applied;
    const V3<V> b_cross_w1 = cross(b, w1);
    V nu_dot = w0, nu_ddot(0.0), gg = plus_3w0sq, nu(0.0);
    if constexpr (S::kEccentric) {
      // q = 1 + e cos ν, ν' = ecc_rate q², ν'' = −2e sin ν ecc_rate q ν', 3μ/r³ = ecc_gg q³.
      nu = x[S::kNu];
      V sin_nu, cos_nu;
      lane_sincos(nu, sin_nu, cos_nu);
      const V qq = vfma(at(s.ecc_e), cos_nu, V(1.0));
      const V rate_q = at(s.ecc_rate) * qq;
      nu_dot = rate_q * qq;
      nu_ddot = ((at(s.minus_2e) * sin_nu) * rate_q) * nu_dot;
      gg = (at(s.ecc_gg) * qq) * (qq * qq);
    }
    const V3<V> w = fma3(nu_dot, b, w1);
    V3<V> r;
    if constexpr (kPrincipal) {
      const V3<V> aa{a.y * a.z, a.z * a.x, a.x * a.y};
      const V3<V> g{vfms(w.y, w.z, gg * aa.x), vfms(w.z, w.x, gg * aa.y),
                    vfms(w.x, w.y, gg * aa.z)};  // ωω − 3ω0² αα
      r = fma3(gyro, g, M);
      if constexpr (S::kWheels) r = r - cross(w, H);
    } else {
      V3<V> tw = theta * w;
      if constexpr (S::kWheels) tw = tw + H;
      r = (M - cross(w, tw)) + gg * cross(a, theta * a);
    }
    add_external(r, a, b, vfma(V(c), dt, t0), nu);
    V3<V> w1_dot = fma3(V(-nu_dot), b_cross_w1, j_inv * r);
    if constexpr (S::kEccentric) w1_dot = fma3(V(-nu_ddot), b, w1_dot);
    const V3<V> a_dot = cross(a, w1);
    dx[0] = w1_dot.x, dx[1] = w1_dot.y, dx[2] = w1_dot.z;
    dx[3] = a_dot.x, dx[4] = a_dot.y, dx[5] = a_dot.z;
    dx[6] = b_cross_w1.x, dx[7] = b_cross_w1.y, dx[8] = b_cross_w1.z;
    if constexpr (S::kWheels) {
      V3<V> accel = fma3(nu_dot, b_cross_w1, w1_dot);  // ω' = ω1' + ν'(β×ω1) + ν''β
      if constexpr (S::kEccentric) accel = fma3(nu_ddot, b, accel);
      const V3<V> I = load3<V>(s.wheel_I, lane);
      dx[S::kH] = vfms(V(-I.x), accel.x, M.x);
      dx[S::kH + 1] = vfms(V(-I.y), accel.y, M.y);
      dx[S::kH + 2] = vfms(V(-I.z), accel.z, M.z);
    }
    if constexpr (S::kEccentric) dx[S::kNu] = nu_dot;
  }
};

// ---- The Runge–Kutta pairs ---------------------------------------------------------------

// Dormand–Prince 5(4) (the pair of odeint's runge_kutta_dopri5), first same as last: its
// seventh stage is the derivative at the step's end.
struct Dopri5Tableau {
  static constexpr std::size_t kStages = 7;
  static constexpr bool kFsal = true;
  static constexpr int kOrder = 5, kErrorOrder = 4;  // as odeint's controller reads them
  static constexpr int kRhsPerStep = 6;
  static constexpr bool kDop853Controller = false;  // odeint's rule, as for odeint's dopri5
  static constexpr double c[kStages] = {0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0};
  static constexpr double a[kStages][kStages] = {
      {},
      {1.0 / 5.0},
      {3.0 / 40.0, 9.0 / 40.0},
      {44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0},
      {19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0},
      {9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0},
      {35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0}};
  // b − b̂ (b is the last row of a).
  static constexpr double e[kStages] = {35.0 / 384.0 - 5179.0 / 57600.0,
                                        0.0,
                                        500.0 / 1113.0 - 7571.0 / 16695.0,
                                        125.0 / 192.0 - 393.0 / 640.0,
                                        -2187.0 / 6784.0 + 92097.0 / 339200.0,
                                        11.0 / 84.0 - 187.0 / 2100.0,
                                        -1.0 / 40.0};
};

// Dormand–Prince 8(5,3) (run/dop853.hpp), with Hairer's combined error estimate.
struct Dop853Tableau {
  static constexpr std::size_t kStages = dop853::kStages;
  static constexpr bool kFsal = false;
  static constexpr int kOrder = 8, kErrorOrder = 7;
  static constexpr int kRhsPerStep = 12;           // 11 stages and the derivative at the step's end
  static constexpr bool kDop853Controller = true;  // DOP853's controller (run/dop853.hpp)
};

template <class Tab>
constexpr double coef_a(std::size_t s, std::size_t j) {
  if constexpr (std::is_same_v<Tab, Dop853Tableau>)
    return dop853::a[s][j];
  else
    return Tab::a[s][j];
}
// The node c_s of stage s (its time t + c_s dt).
template <class Tab>
constexpr double coef_c(std::size_t s) {
  if constexpr (std::is_same_v<Tab, Dop853Tableau>)
    return dop853::c[s];
  else
    return Tab::c[s];
}

// Σ_{j ∈ J} w(j) k_j[i] over the nonzero weights, in two chains of fused multiply-adds (the
// even and the odd terms, so that the chain of dependent operations is half as long) added at
// the end: the order is fixed at compile time, the same for every V.
template <class Wt, std::size_t... J>
constexpr auto nonzero_terms(std::index_sequence<J...>) {
  constexpr std::size_t n = ((Wt{}(J) != 0.0 ? 1 : 0) + ...);
  std::array<std::size_t, n> idx{};
  std::size_t at = 0;
  ((Wt{}(J) != 0.0 ? (idx[at++] = J, 0) : 0), ...);
  return idx;
}
template <class V, std::size_t Sg, std::size_t N, class Wt, std::size_t... J>
[[gnu::always_inline]] inline V weighted(const V (&k)[Sg][N], std::size_t i, Wt /*weights*/,
                                         std::index_sequence<J...> js) {
  static constexpr auto idx = nonzero_terms<Wt>(js);
  constexpr std::size_t n = idx.size();
  V even = V(Wt{}(idx[0])) * k[idx[0]][i];
  if constexpr (n == 1) {
    return even;
  } else {
    V odd = V(Wt{}(idx[1])) * k[idx[1]][i];
    [&]<std::size_t... T>(std::index_sequence<T...>) __attribute__((always_inline)) {
      (([&]() __attribute__((always_inline)) {
         constexpr std::size_t t = T + 2;
         if constexpr (t % 2 == 0)
           even = vfma(V(Wt{}(idx[t])), k[idx[t]][i], even);
         else
           odd = vfma(V(Wt{}(idx[t])), k[idx[t]][i], odd);
       }()),
       ...);
    }
    (std::make_index_sequence<n - 2>{});
    return even + odd;
  }
}

template <class Tab, std::size_t S>
struct StageWeights {
  constexpr double operator()(std::size_t j) const { return coef_a<Tab>(S, j); }
};
struct Dop853B {
  constexpr double operator()(std::size_t j) const { return dop853::b[j]; }
};
struct Dop853E5 {
  constexpr double operator()(std::size_t j) const { return dop853::e5[j]; }
};
struct Dop853E3 {
  constexpr double operator()(std::size_t j) const { return dop853::e3[j]; }
};
struct Dopri5E {
  constexpr double operator()(std::size_t j) const { return Dopri5Tableau::e[j]; }
};

// One step of size dt from x (derivative k1): the end state xn, its derivative kn, the torque
// One step of size dt from x at t0 (derivative k1): the end state xn, its derivative kn, the
// applied torque M_end there with the limits acting, and the error estimate xerr (per
// component, before scaling).
template <class Tab, class V, class S, std::size_t W>
[[gnu::always_inline]] inline void rk_step(const Loop<V, S, W>& f, const V& t0, const V* x,
                                           const V* k1, const V& dt, V* xn, V* kn,
                                           typename Loop<V, S, W>::Applied& M_end, V* xerr) {
  constexpr std::size_t St = Tab::kStages, N = S::kN;
  V k[St][N];
  _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) k[0][i] = k1[i];
  [&]<std::size_t... Ss>(std::index_sequence<Ss...>) __attribute__((always_inline)) {
    (([&]() __attribute__((always_inline)) {
       constexpr std::size_t s = Ss + 1;
       V tmp[S::kN];  // (S::kN, not N: GCC 12 fails on a captured constant here)
       _Pragma("GCC unroll 13") for (std::size_t i = 0; i < S::kN; ++i) tmp[i] =
           vfma(dt, weighted(k, i, StageWeights<Tab, s>{}, std::make_index_sequence<s>{}), x[i]);
       f.rhs(t0, coef_c<Tab>(s), dt, tmp, k[s],
             Tab::kFsal && s == Tab::kStages - 1 ? &M_end : nullptr);
       if constexpr (Tab::kFsal && s == Tab::kStages - 1)
         _Pragma("GCC unroll 13") for (std::size_t i = 0; i < S::kN; ++i) xn[i] =
             tmp[i];  // the last stage is at the end
     }()),
     ...);
  }
  (std::make_index_sequence<St - 1>{});
  if constexpr (Tab::kFsal) {
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) kn[i] = k[St - 1][i];
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) xerr[i] =
        dt * weighted(k, i, Dopri5E{}, std::make_index_sequence<St>{});
  } else {
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) xn[i] =
        vfma(dt, weighted(k, i, Dop853B{}, std::make_index_sequence<St>{}), x[i]);
    f.rhs(t0, 1.0, dt, xn, kn, &M_end);
    // err = err5 · ‖err5‖ / √(‖err5‖² + 0.01 ‖err3‖²) (run/dop853.hpp).
    V s5[N], n5(0.0), n3(0.0);
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) {
      s5[i] = weighted(k, i, Dop853E5{}, std::make_index_sequence<St>{});
      const V s3 = weighted(k, i, Dop853E3{}, std::make_index_sequence<St>{});
      n5 = vfma(s5[i], s5[i], n5);
      n3 = vfma(s3, s3, n3);
    }
    const V den = vsqrt(vfma(V(0.01), n3, n5));
    const V factor = vselect<V>(den > V(0.0), vsqrt(n5) / den, V(1.0));
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) xerr[i] = dt * s5[i] * factor;
  }
}

// The monitor's and the torque statistics' quantities at a step's end state (run/monitor.hpp).
template <class V>
struct StepEnd {
  V drift, rate, momentum, sn, cn, sm, cm, lyapunov;
  V torque_norm, torque_limited, momentum_limited;
  V3<V> torque_abs, momentum_abs;
};

// p[lane...] = v where mask holds; the rest of p unchanged.
template <class V, class M>
[[gnu::always_inline]] inline void store_where(double* p, const M& mask, const V& v) {
  vstore(p, vselect<V>(mask, v, vload<V>(p)));
}

// The quiet steps of the lanes that take them (Slots, "Quiet steps"): an accepted step with a
// usable next step size that ends before the horizon and before the next control event and
// stays within the monitor's quiet bounds (Monitor::quiet_bounds), or a rejected one whose
// shrunk step stays usable, when no check of the guarded loop is due (quiet_left). The lane's
// time, step size, counters and running quantities move on exactly as the driver's after() and
// prepare(), the monitor's observe_parts and ActuatorStats::step_parts would move them; every
// other active lane is flagged an event. The driver's step-by-step path (every step an event)
// is the reference: tests/run/test_lanes.cpp checks that both give the same bits.
// Sampled-data control in the kernel, for the lanes `due` whose accepted quiet step ended at t1
// on their next control event and whose measurement is the state plus a bias (kernel_samples):
// the samples and switches due at t1 exactly as the driver's process_samples (lanes.cpp) and
// ControlClock take them — each sample's torque by the law at the measured state, each switch
// to the held torque through the limits that depend on it alone — then, where any was due, the
// derivative and the applied torque at t1 with the torque now held (run.cpp restarts its stepper
// there). Returns the next control event of every lane (t_event where none was due).
template <class V, class S, std::size_t W, class M>
[[gnu::noinline]] V take_samples(const Loop<V, S, W>& f, Slots<W>& s, std::size_t lane,
                                 const M& due, const V& t1, const V& t_event) {
  const V zero(0.0), one(1.0);
  V x[S::kN];
  for (std::size_t i = 0; i < S::kN; ++i) x[i] = vload<V>(&s.x[i][lane]);
  const V3<V> w1{x[0], x[1], x[2]}, a{x[3], x[4], x[5]}, b{x[6], x[7], x[8]};
  V3<V> H{zero, zero, zero};
  if constexpr (S::kWheels) H = {x[S::kH], x[S::kH + 1], x[S::kH + 2]};
  const V period = vload<V>(&s.period[lane]), delay = vload<V>(&s.delay[lane]);
  V ns = vload<V>(&s.next_sample[lane]), nw = vload<V>(&s.next_switch[lane]);
  V3<V> pend[2] = {load3<V>(s.pending[0], lane), load3<V>(s.pending[1], lane)};
  V3<V> bprev = load3<V>(s.beta_prev, lane), held = load3<V>(s.held, lane);
  const auto sel3 =
      [](const auto& m, const V3<V>& p, const V3<V>& q) __attribute__((always_inline)) {
    return V3<V>{vselect<V>(m, p.x, q.x), vselect<V>(m, p.y, q.y), vselect<V>(m, p.z, q.z)};
  };
  auto switched = due && zero != zero;
  auto restart = switched;
  // At most a switch, a sample and its switch are due at one time (delay ≤ period).
  for (int it = 0; it < 4; ++it) {
    const auto sw = due && nw < ns && (nw * period) + delay <= t1;
    const auto sm = due && !sw && ns * period <= t1;
    if (!any_of(sw || sm)) break;
    held = sel3(sw, sel3(is_odd(nw), pend[1], pend[0]), held);
    nw = vselect<V>(sw, nw + one, nw);
    if (any_of(sm)) {
      // The measured state: the true one plus the rate bias (SensorNoise::measure without noise).
      const auto biased = vload<V>(&s.has_bias[lane]) != zero;
      V3<V> w1m = sel3(biased, w1 + load3<V>(s.rate_bias, lane), w1);
      if constexpr (S::kLaw == Law::rate_free) {
        // β' as the backward difference of the last two attitude samples (zero at t_0); the law
        // reads ω1 only through β×ω1, and β'×β gives β×ω1 = β'.
        const V3<V> rate{(b.x - bprev.x) / period, (b.y - bprev.y) / period,
                         (b.z - bprev.z) / period};
        w1m = cross(sel3(ns == zero, V3<V>{zero, zero, zero}, rate), b);
        bprev = sel3(sm, b, bprev);
      }
      const V3<V> command = f.law_torque(w1m, a, b, H);
      const auto odd_s = is_odd(ns);
      pend[1] = sel3(sm && odd_s, command, pend[1]);
      pend[0] = sel3(sm && !odd_s, command, pend[0]);
      ns = vselect<V>(sm, ns + one, ns);
    }
    switched = switched || sw;
    restart = restart || sw || sm;
  }
  const auto store3 = [&](double(&p)[3][W], const V3<V>& v) __attribute__((always_inline)) {
    vstore(&p[0][lane], v.x);
    vstore(&p[1][lane], v.y);
    vstore(&p[2][lane], v.z);
  };
  if (any_of(switched)) {
    const V3Masked<V> lim = f.limit_torque(held);
    store3(s.held, sel3(switched, lim.v, load3<V>(s.held, lane)));
    vstore(&s.held_limited[lane], vselect<V>(switched, lim.flag, vload<V>(&s.held_limited[lane])));
  }
  store3(s.pending[0], pend[0]);
  store3(s.pending[1], pend[1]);
  store3(s.beta_prev, bprev);
  vstore(&s.next_sample[lane], ns);
  vstore(&s.next_switch[lane], nw);
  if (any_of(restart)) {
    V k[S::kN];
    typename Loop<V, S, W>::Applied applied;
    f.rhs(t1, 0.0, zero, x, k, &applied);
    for (std::size_t i = 0; i < S::kN; ++i) store_where(&s.k[i][lane], restart, k[i]);
    store_where(&s.left_norm[lane], restart, vsqrt(dot(applied.M, applied.M)));
    store_where(&s.left_torque_limited[lane], restart, applied.torque_limited);
    store_where(&s.left_momentum_limited[lane], restart, applied.momentum_limited);
    store_where(&s.quiet_restarts[lane], restart, vload<V>(&s.quiet_restarts[lane]) + one);
  }
  const V ts = ns * period;
  return vselect<V>(due, vselect<V>(nw < ns, vmin(ts, (nw * period) + delay), ts), t_event);
}

// Whether the monitor would let the step ending at t1 with quantities q pass unobserved
// (Monitor::quiet_bounds): both errors stay on the side of the tolerance they were on
// (was_inside), the rest state does not change, the rate and momentum stay within their bounds,
// a lane inside the tolerance stays above its certificate level, and no dwell time is reached.
template <class V, std::size_t W, class M>
[[gnu::always_inline]] inline auto quiet_monitor_ok(const Slots<W>& s, std::size_t lane,
                                                    const StepEnd<V>& q, const V& t1,
                                                    const M& was_inside) {
  const V zero(0.0);
  // ToleranceTest::side of each error: −1 surely inside (neg), +1 surely outside (pos), else
  // undecided; the parts of a finite state are finite unless they overflow, which is undecided.
  const V lo = vload<V>(&s.tan_lo[lane]), hi = vload<V>(&s.tan_hi[lane]);
  const auto [neg_n, pos_n] = run_detail::tolerance_sides<Unit>(q.sn, q.cn, lo, hi);
  const auto [neg_m, pos_m] = run_detail::tolerance_sides<Unit>(q.sm, q.cm, lo, hi);
  const auto inside = neg_n && neg_m;
  const auto outside = (pos_n || pos_m) && (neg_n || pos_n) && (neg_m || pos_m);
  const auto at_rest = vload<V>(&s.at_rest[lane]) != zero;
  const auto rest_now = q.rate < vload<V>(&s.rate_tol[lane]);
  return ((was_inside && inside) || (!was_inside && outside)) &&
         ((at_rest && rest_now) || (!at_rest && !rest_now)) &&
         q.rate <= vload<V>(&s.rate_bound[lane]) &&
         q.momentum <= vload<V>(&s.momentum_bound[lane]) &&
         !(was_inside && q.lyapunov < vload<V>(&s.cert_level[lane])) &&
         !(t1 - vload<V>(&s.rest_since[lane]) >= vload<V>(&s.dwell[lane]));
}

// ActuatorStats::step_parts over [t0, t1] for the lanes that take their quiet step, with the
// torque at the step's end (the one held during it): the effort, its square, the saturated
// time, the time at the momentum limit, the peaks, and the step's end as the next one's start.
template <class V, std::size_t W, class M>
[[gnu::always_inline]] inline void add_quiet_torque_step(Slots<W>& s, std::size_t lane,
                                                         const M& take, const StepEnd<V>& q,
                                                         const V& t0, const V& t1) {
  const V zero(0.0), one(1.0);
  const V left_tl = vload<V>(&s.left_torque_limited[lane]);
  const V left_ml = vload<V>(&s.left_momentum_limited[lane]);
  const V left_any = vselect<V>(left_tl != zero || left_ml != zero, one, zero);
  const V right_any = vselect<V>(q.torque_limited != zero || q.momentum_limited != zero, one, zero);
  V effort = vload<V>(&s.effort[lane]), square = vload<V>(&s.square[lane]);
  V saturated = vload<V>(&s.saturated[lane]), at_limit = vload<V>(&s.at_momentum_limit[lane]);
  run_detail::add_torque_step<Unit>(effort, square, saturated, at_limit, t1 - t0,
                                    vload<V>(&s.left_norm[lane]), q.torque_norm, left_any,
                                    right_any, left_ml, q.momentum_limited);
  store_where(&s.effort[lane], take, effort);
  store_where(&s.square[lane], take, square);
  store_where(&s.saturated[lane], take, saturated);
  store_where(&s.at_momentum_limit[lane], take, at_limit);
  const V* tabs[3] = {&q.torque_abs.x, &q.torque_abs.y, &q.torque_abs.z};
  const V* habs[3] = {&q.momentum_abs.x, &q.momentum_abs.y, &q.momentum_abs.z};
  for (std::size_t i = 0; i < 3; ++i) {
    store_where(&s.torque_peak[i][lane], take, vmax(vload<V>(&s.torque_peak[i][lane]), *tabs[i]));
    store_where(&s.momentum_peak[i][lane], take,
                vmax(vload<V>(&s.momentum_peak[i][lane]), *habs[i]));
  }
  store_where(&s.left_norm[lane], take, q.torque_norm);
  store_where(&s.left_torque_limited[lane], take, q.torque_limited);
  store_where(&s.left_momentum_limited[lane], take, q.momentum_limited);
}

// Monitor::observe_parts of the quiet step ending at t1 for the lanes that take it, and the
// window's point staged in this row (NaN in a lane that takes none).
template <class V, std::size_t W, class M, class I>
[[gnu::always_inline]] inline void observe_quiet_step(Slots<W>& s, std::size_t lane, const M& take,
                                                      const I& was_inside, const StepEnd<V>& q,
                                                      const V& t1) {
  store_where(&s.drift_max[lane], take, vmax(vload<V>(&s.drift_max[lane]), q.drift));
  store_where(&s.rate_max[lane], take, vmax(vload<V>(&s.rate_max[lane]), q.rate));
  store_where(&s.momentum_max[lane], take, vmax(vload<V>(&s.momentum_max[lane]), q.momentum));
  store_where(&s.last_above[lane], take && !was_inside, t1);
  store_where(&s.e_last[0][lane], take, q.sn);
  store_where(&s.e_last[1][lane], take, q.cn);
  store_where(&s.e_last[2][lane], take, q.sm);
  store_where(&s.e_last[3][lane], take, q.cm);
  vstore(&s.stage_t[s.row][lane],
         vselect<V>(take, t1, V(std::numeric_limits<double>::quiet_NaN())));
  vstore(&s.stage_e[s.row][0][lane], q.sn);
  vstore(&s.stage_e[s.row][1][lane], q.cn);
  vstore(&s.stage_e[s.row][2][lane], q.sm);
  vstore(&s.stage_e[s.row][3][lane], q.cm);
  vstore(&s.stage_rate[s.row][lane], q.rate);
}

// The driver's prepare() after the quiet steps (taken where `take`, retried smaller where only
// `quiet`): dt = min(dt, max_step, t_final − t), then cut to end on the next control event; the
// lane's time, event, rejection flag and counters move on; every other lane is an event.
template <class V, std::size_t W, class M, class Q>
[[gnu::always_inline]] inline void prepare_after_quiet_step(Slots<W>& s, std::size_t lane,
                                                            const M& take, const Q& quiet,
                                                            const V& t0, const V& t1,
                                                            const V& dt_next, const V& dt_reject,
                                                            const V& t_next_event) {
  const V zero(0.0), one(1.0);
  const V t_final = vload<V>(&s.t_final[lane]), max_step = vload<V>(&s.max_step[lane]);
  const V quiet_left = vload<V>(&s.quiet_left[lane]);
  const V t_start = vselect<V>(take, t1, t0);
  const V h = vmin(vmin(vselect<V>(take, dt_next, dt_reject), max_step), t_final - t_start);
  const V to_next = t_next_event - t_start;
  const auto cut = to_next <= h;
  store_where(&s.dt[lane], quiet, vselect<V>(cut, to_next, h));
  store_where(&s.dt_free[lane], quiet, h);
  store_where(&s.to_event[lane], quiet, vselect<V>(cut, one, zero));
  store_where(&s.t_event[lane], take, t_next_event);
  store_where(&s.t[lane], take, t1);
  store_where(&s.rejected[lane], quiet, vselect<V>(take, zero, one));
  store_where(&s.quiet_left[lane], quiet, quiet_left - one);
  store_where(&s.quiet_attempts[lane], quiet, vload<V>(&s.quiet_attempts[lane]) + one);
  store_where(&s.quiet_steps[lane], take, vload<V>(&s.quiet_steps[lane]) + one);
  vstore(&s.event[lane], vselect<V>(quiet, zero, one));
}

template <class V, bool kDop853Controller, class F, std::size_t W, class M>
[[gnu::always_inline]] inline void quiet_step(const F& f, Slots<W>& s, std::size_t lane,
                                              const M& accepted, const V& err, const V& dt,
                                              const V& dt_accept, const V& dt_reject,
                                              const StepEnd<V>& q) {
  const V zero(0.0), one(1.0);
  const auto usable = [&](const V& h) __attribute__((always_inline)) {
    return h > zero && is_finite(h);
  };
  const V t0 = vload<V>(&s.t[lane]);
  const V t_final = vload<V>(&s.t_final[lane]);
  const V quiet_left = vload<V>(&s.quiet_left[lane]);
  const V was_rejected = vload<V>(&s.rejected[lane]);
  const V t_event = vload<V>(&s.t_event[lane]);
  const auto may = (vload<V>(&s.quiet_ok[lane]) != zero) && quiet_left > V(0.5);
  // DOP853's controller does not grow the step that follows a rejection (the driver's after()).
  V dt_next = dt_accept;
  if constexpr (kDop853Controller)
    dt_next = vselect<V>(was_rejected != zero, vmin(dt_accept, dt), dt_accept);
  // A step cut to end on a control event ends exactly there, and the cut says nothing about the
  // step size (run.cpp's guarded loop).
  const auto to_event = vload<V>(&s.to_event[lane]) != zero;
  const V t1 = vselect<V>(to_event, t_event, t0 + dt);
  dt_next = vselect<V>(to_event, vmax(dt_next, vload<V>(&s.dt_free[lane])), dt_next);

  const auto was_inside = vload<V>(&s.was_inside[lane]) != zero;
  const auto monitor_ok = quiet_monitor_ok(s, lane, q, t1, was_inside);
  // The guarded loop's after() and prepare() of an accepted step and of a rejected one; an
  // accepted step that reaches the next control event is an event (its sample or switch) unless
  // the kernel may take the lane's samples itself.
  const auto at_event = t1 >= t_event;
  const auto take = may && accepted && usable(dt_next) && t1 < t_final && monitor_ok &&
                    (!at_event || vload<V>(&s.kernel_samples[lane]) != zero);
  const auto reject =
      may && err > one && dt_reject >= vload<V>(&s.min_step[lane]) && is_finite(dt_reject);
  const auto quiet = take || reject;

  add_quiet_torque_step(s, lane, take, q, t0, t1);
  observe_quiet_step(s, lane, take, was_inside, q, t1);
  // The samples and switches at t1 (run.cpp's StepBook::accepted after the monitor), which
  // change the torque from there on.
  V t_next_event = t_event;
  if (f.features & lanes::kKernelSamples) {
    const auto due = take && at_event;
    if (any_of(due)) t_next_event = take_samples(f, s, lane, due, t1, t_event);
  }
  prepare_after_quiet_step(s, lane, take, quiet, t0, t1, dt_next, dt_reject, t_next_event);
}

// odeint's error norm of a step from x (derivative k1) to xn with error estimate xerr: the
// largest ratio num_i / den_i, found by comparing cross products (num_i den < num den_i) and
// divided once: one division instead of N. A NaN ratio never wins, as in odeint's maximum.
// fin is 1 where every component of xn is finite, else 0.
template <class V, std::size_t N>
[[gnu::always_inline]] inline V error_norm(const V (&x)[N], const V (&k1)[N], const V (&xn)[N],
                                           const V (&xerr)[N], const V& dt, const V& atol,
                                           const V& rtol, V& fin) {
  const V abs_dt = vabs(dt);
  V num(0.0), den(1.0);
  fin = V(1.0);
  _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) {
    const V num_i = vabs(xerr[i]);
    const V den_i = vfma(rtol, vfma(abs_dt, vabs(k1[i]), vabs(x[i])), atol);
    const auto larger = num * den_i < num_i * den;
    num = vselect<V>(larger, num_i, num);
    den = vselect<V>(larger, den_i, den);
    fin = fin * finite01(xn[i]);
  }
  return num / den;
}

// The step's start (x, k1) into xp, kp, and its end (xn, kn) as the state where accepted.
template <class V, std::size_t N, std::size_t W, class M>
[[gnu::always_inline]] inline void move_accepted(Slots<W>& s, std::size_t lane, const M& accepted,
                                                 const V (&x)[N], const V (&k1)[N],
                                                 const V (&xn)[N], const V (&kn)[N]) {
  _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) {
    vstore(&s.xp[i][lane], x[i]);
    vstore(&s.kp[i][lane], k1[i]);
    vstore(&s.x[i][lane], vselect<V>(accepted, xn[i], x[i]));
    vstore(&s.k[i][lane], vselect<V>(accepted, kn[i], k1[i]));
  }
}

// The pair's next step sizes after a step of size dt with error err (see step_lanes): an
// accepted lane's, into dt_accept and returned, and a rejected one's, into dt_reject.
template <class V, class Tab, std::size_t W>
[[gnu::always_inline]] inline V next_step_sizes(Slots<W>& s, std::size_t lane, const V& err,
                                                const V& dt) {
  V dt_accept;
  if constexpr (Tab::kDop853Controller) {
    // DOP853's own controller (Hairer's code: safety 0.9, exponent 1/8, factors within
    // [1/3, 6]); the driver caps the growth at 1 after a rejected attempt.
    const V fac = V(0.9) * grow_root<8>(err);
    dt_accept = dt * vmin(V(6.0), vmax(V(1.0 / 3.0), fac));
    vstore(&s.dt_reject[lane], dt * vmax(V(1.0 / 3.0), fac));
  } else {
    constexpr double kMinError = [] {
      double r = 1.0;
      for (int i = 0; i < Tab::kOrder; ++i) r /= 5.0;
      return r;
    }();
    const V grow = V(0.9) * grow_root<Tab::kOrder>(vmax(V(kMinError), err));
    dt_accept = vselect<V>(err < V(0.5), dt * grow, dt);
    // Only a rejected lane reads its shrunk step, so the roots are taken only when one is.
    // The root of a huge error only needs to reach the 0.2 floor: clamp it to stay finite.
    if (any_of(err > V(1.0))) {
      const V shrink = V(0.9) * inv_root<Tab::kErrorOrder - 1>(vmin(err, V(1e300)));
      vstore(&s.dt_reject[lane], dt * vmax(shrink, V(0.2)));
    }
  }
  vstore(&s.dt_accept[lane], dt_accept);
  return dt_accept;
}

// V = ½ ω1ᵀJω1 + U, 2U = 3ω0²(α−n)ᵀΘ(α−n) − ω0²(β−m)ᵀΘ(β−m) + λ|β−m|², needed only by a lane
// with a certificate whose errors (in q) may both be inside the tolerance (run/monitor.hpp asks
// for V only then): skipped when no lane is such; NaN then.
template <class V, class S, std::size_t W>
[[gnu::always_inline]] inline V lyapunov_where_needed(const Loop<V, S, W>& f, const Slots<W>& s,
                                                      std::size_t lane, const V3<V>& w1,
                                                      const V3<V>& a, const V3<V>& b,
                                                      const StepEnd<V>& q) {
  const V t_out = vload<V>(&s.tan_outside[lane]);
  const auto may_need_V = (vload<V>(&s.has_certificate[lane]) != V(0.0)) &&
                          !(q.sn > q.cn * t_out) && !(q.sm > q.cm * t_out);
  V lyapunov = V(std::numeric_limits<double>::quiet_NaN());
  if (any_of(may_need_V)) {
    const V3<V> da = a - f.n, db = b - f.m;
    const V U = V(0.5) * ((f.plus_3w0sq * dot(da, f.theta * da) - f.w0sq * dot(db, f.theta * db)) +
                          f.lambda * dot(db, db));
    lyapunov = V(0.5) * dot(w1, f.J * w1) + U;
  }
  return lyapunov;
}

// The monitor's quantities at the end state xn (run/monitor.hpp), into q and the slots: the
// invariants' drift, the rate, the wheel momentum, the pointing errors' parts and V.
template <class V, class S, std::size_t W>
[[gnu::always_inline]] inline void monitor_quantities(const Loop<V, S, W>& f, Slots<W>& s,
                                                      std::size_t lane, const V (&xn)[S::kN],
                                                      StepEnd<V>& q) {
  const V3<V> w1{xn[0], xn[1], xn[2]}, a{xn[3], xn[4], xn[5]}, b{xn[6], xn[7], xn[8]};
  const V one(1.0);
  q.drift = vmax(vmax(vabs(vsqrt(dot(a, a)) - one), vabs(vsqrt(dot(b, b)) - one)), vabs(dot(a, b)));
  q.rate = vsqrt(dot(w1, w1));
  q.momentum = V(0.0);
  q.momentum_abs = {V(0.0), V(0.0), V(0.0)};
  if constexpr (S::kWheels) {
    const V3<V> H{xn[S::kH], xn[S::kH + 1], xn[S::kH + 2]};
    q.momentum = vsqrt(dot(H, H));
    q.momentum_abs = {vabs(H.x), vabs(H.y), vabs(H.z)};
  }
  vstore(&s.drift[lane], q.drift);
  vstore(&s.rate[lane], q.rate);
  vstore(&s.momentum[lane], q.momentum);
  const V3<V> axn = cross(a, f.n), bxm = cross(b, f.m);
  q.sn = vsqrt(dot(axn, axn)), q.cn = dot(a, f.n);
  q.sm = vsqrt(dot(bxm, bxm)), q.cm = dot(b, f.m);
  vstore(&s.sn[lane], q.sn);
  vstore(&s.cn[lane], q.cn);
  vstore(&s.sm[lane], q.sm);
  vstore(&s.cm[lane], q.cm);
  q.lyapunov = lyapunov_where_needed(f, s, lane, w1, a, b, q);
  vstore(&s.V[lane], q.lyapunov);
}

// The torque statistics' quantities of the torque applied at the end state, into q and the
// slots.
template <class V, std::size_t W, class A>
[[gnu::always_inline]] inline void torque_quantities(Slots<W>& s, std::size_t lane,
                                                     const A& applied, StepEnd<V>& q) {
  q.torque_norm = vsqrt(dot(applied.M, applied.M));
  q.torque_abs = {vabs(applied.M.x), vabs(applied.M.y), vabs(applied.M.z)};
  q.torque_limited = applied.torque_limited;
  q.momentum_limited = applied.momentum_limited;
  vstore(&s.torque_norm[lane], q.torque_norm);
  vstore(&s.torque_limited[lane], q.torque_limited);
  vstore(&s.momentum_limited[lane], q.momentum_limited);
  for (std::size_t i = 0; i < 3; ++i) {
    const V* tabs[3] = {&q.torque_abs.x, &q.torque_abs.y, &q.torque_abs.z};
    const V* habs[3] = {&q.momentum_abs.x, &q.momentum_abs.y, &q.momentum_abs.z};
    vstore(&s.torque_abs[i][lane], *tabs[i]);
    vstore(&s.momentum_abs[i][lane], *habs[i]);
  }
}

// One attempted step of every lane of `s`, with odeint's error norm (controlled_runge_kutta,
// default_error_checker)
//   err = max_i |xerr_i| / (atol + rtol (|x_i| + |dt| |k1_i|)),
// and the pair's step-size rule: for dopri5 odeint's (default_step_adjuster)
//   rejected (err > 1): dt · max(0.9 err^(−1/(q−1)), 0.2),
//   accepted: dt · 0.9 max(5^−p, err)^(−1/p) if err < 0.5, else dt,
// p the order and q the error order of the pair; for dop853 that of Hairer's DOP853
//   rejected: dt · max(1/3, 0.9 err^(−1/8)),  accepted: dt · min(6, max(1/3, 0.9 err^(−1/8))),
// no growth on the step after a rejection (run/dop853.hpp, Dop853StepAdjuster). The lanes'
// accept/reject logic is the driver's (run/lanes.cpp), and for quiet steps quiet_step's.
template <class V, class S, class Tab, std::size_t W>
void step_lanes(Slots<W>& s) {
  constexpr std::size_t kV = width_of<V>(), N = S::kN;
  static_assert(W % kV == 0);
  for (std::size_t lane = 0; lane < W; lane += kV) {
    const Loop<V, S, W> f(s, lane);
    V x[N], k1[N], xn[N], kn[N], xerr[N];
    _Pragma("GCC unroll 13") for (std::size_t i = 0; i < N; ++i) {
      x[i] = vload<V>(&s.x[i][lane]);
      k1[i] = vload<V>(&s.k[i][lane]);
    }
    const V dt = vload<V>(&s.dt[lane]), t0 = vload<V>(&s.t[lane]);
    typename Loop<V, S, W>::Applied M;  // the torque at the end state, for the statistics
    rk_step<Tab>(f, t0, x, k1, dt, xn, kn, M, xerr);

    V fin;
    const V err =
        error_norm(x, k1, xn, xerr, dt, vload<V>(&s.atol[lane]), vload<V>(&s.rtol[lane]), fin);
    // The accepted lanes move on (the driver, run/lanes.cpp, accepts by the same rule).
    const auto accepted =
        (vload<V>(&s.integrating[lane]) != V(0.0)) && !(err > V(1.0)) && (fin != V(0.0));
    move_accepted(s, lane, accepted, x, k1, xn, kn);
    vstore(&s.err[lane], err);
    vstore(&s.finite[lane], fin);
    const V dt_accept = next_step_sizes<V, Tab>(s, lane, err, dt);

    StepEnd<V> q;
    monitor_quantities(f, s, lane, xn, q);
    torque_quantities(s, lane, M, q);
    // dt_reject from the slot: a dopri5 lane that is not rejected may not have computed it.
    quiet_step<V, Tab::kDop853Controller>(f, s, lane, accepted, err, dt, dt_accept,
                                          vload<V>(&s.dt_reject[lane]), q);
  }
}

// ---- For the driver (run/lanes.cpp): the same arithmetic, one lane at a time --------------

// The derivative of lane `lane`'s loop at its state x and time t (a run's first derivative,
// and the derivative after its held torque changed), by the same arithmetic as the steps.
template <class S, std::size_t W>
void derivative_of_lane(const Slots<W>& s, std::size_t lane, double* dx) {
  const Loop<double, S, W> f(s, lane);
  double x[S::kN];
  for (std::size_t i = 0; i < S::kN; ++i) x[i] = s.x[i][lane];
  f.rhs(s.t[lane], 0.0, 0.0, x, dx);
}

// The applied torque of lane `lane` at its state, with the limits acting there (1: acted);
// returns its norm.
template <class S, std::size_t W>
double applied_torque_of_lane(const Slots<W>& s, std::size_t lane, double* M,
                              double& torque_limited, double& momentum_limited) {
  const Loop<double, S, W> f(s, lane);
  const auto v3 = [&](std::size_t i) {
    return V3<double>{s.x[i][lane], s.x[i + 1][lane], s.x[i + 2][lane]};
  };
  const V3<double> H = S::kWheels ? v3(S::kH) : V3<double>{0.0, 0.0, 0.0};
  const auto r = f.applied_torque(v3(0), v3(3), v3(6), H);
  M[0] = r.M.x, M[1] = r.M.y, M[2] = r.M.z;
  torque_limited = r.torque_limited;
  momentum_limited = r.momentum_limited;
  return vsqrt(dot(r.M, r.M));
}

// The torque lane `lane`'s law commands for the measured ω1, α, β, H (a control sample).
template <class S, std::size_t W>
void law_torque_of_lane(const Slots<W>& s, std::size_t lane, const double* w1, const double* a,
                        const double* b, const double* H, double* M) {
  const Loop<double, S, W> f(s, lane);
  const auto v3 = [](const double* p) { return V3<double>{p[0], p[1], p[2]}; };
  const V3<double> r = f.law_torque(v3(w1), v3(a), v3(b), v3(H));
  M[0] = r.x, M[1] = r.y, M[2] = r.z;
}

// A held torque through the limits that depend on the torque alone; true when one acted.
template <std::size_t W>
bool limit_torque_of_lane(const Slots<W>& s, std::size_t lane, double* M) {
  const Loop<double, Spec<Law::full_state, false, false>, W> f(s, lane);
  const V3Masked<double> r = f.limit_torque({M[0], M[1], M[2]});
  M[0] = r.v.x, M[1] = r.v.y, M[2] = r.v.z;
  return r.flag != 0.0;
}

// f.template operator()<S>() for the loop type S (Spec) of kernel kind `k`: the one dispatch
// from a run-time kind to the kernels' compile-time loops.
template <class F>
decltype(auto) with_spec(const lanes::Kind& k, F&& f) {
  const auto by_orbit = [&]<Law kLaw, bool kPrincipal>() -> decltype(auto) {
    return k.eccentric ? f.template operator()<Spec<kLaw, kPrincipal, true>>()
                       : f.template operator()<Spec<kLaw, kPrincipal, false>>();
  };
  const auto by_axes = [&]<Law kLaw>() -> decltype(auto) {
    return k.principal ? by_orbit.template operator()<kLaw, true>()
                       : by_orbit.template operator()<kLaw, false>();
  };
  switch (k.law) {
    case Law::rate_free:
      return by_axes.template operator()<Law::rate_free>();
    case Law::gyrostat:
      return by_axes.template operator()<Law::gyrostat>();
    case Law::quaternion_pd:
      return by_axes.template operator()<Law::quaternion_pd>();
    case Law::full_state:
      break;
  }
  return by_axes.template operator()<Law::full_state>();
}

// The kernel of `k` over the lane value V (W doubles): each unit's step_fn_* (lane_arch.hpp).
template <class V, std::size_t W>
lanes::StepFn<W> step_fn_for(const lanes::Kind& k) {
  return with_spec(k, [&]<class S>() -> lanes::StepFn<W> {
    return k.pair == lanes::Pair::dopri5 ? &step_lanes<V, S, Dopri5Tableau, W>
                                         : &step_lanes<V, S, Dop853Tableau, W>;
  });
}

}  // namespace basin::BASIN_LANE_NS
