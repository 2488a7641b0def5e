// The arithmetic of runs integrated in SIMD lanes (run/lanes.hpp): one attempted step of an
// embedded Runge–Kutta pair for W runs at once, each lane with its own state, step size,
// constants and tolerances, and the quantities the monitor needs at the step's end.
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
// powers are square roots and a polynomial).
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

#ifndef BASIN_LANE_NS
#define BASIN_LANE_NS lanes_base
#endif

namespace basin::BASIN_LANE_NS {

using lanes::Slots;

// ---- Lane math ---------------------------------------------------------------------------

template <class V>
inline constexpr bool kScalar = std::is_same_v<V, double>;

// The number of lanes in one V.
template <class V>
constexpr std::size_t width_of() {
  if constexpr (kScalar<V>)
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
  else
    return V::load_unaligned(p);
}
template <class V>
[[gnu::always_inline]] inline void vstore(double* p, const V& v) {
  if constexpr (kScalar<V>)
    *p = v;
  else
    v.store_unaligned(p);
}
template <class V, class M>
[[gnu::always_inline]] inline V vselect(const M& mask, const V& a, const V& b) {
  if constexpr (kScalar<V>)
    return mask ? a : b;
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
  else
    return xsimd::sqrt(a);
}
template <class V>
[[gnu::always_inline]] inline V vabs(const V& a) {
  if constexpr (kScalar<V>)
    return __builtin_fabs(a);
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

// ---- The closed loop ---------------------------------------------------------------------

// The constants of the loops in the lanes, loaded once per step.
template <class V, bool kPrincipal>
struct Loop {
  M3<V, kPrincipal> theta, j_inv, J;
  V w0, w0sq, plus_3w0sq, lambda, kd;
  V3<V> p, q, m, n, gyro;

  template <std::size_t W>
  [[gnu::always_inline]] Loop(const Slots<W>& s, std::size_t lane)
      : theta(load33<V, kPrincipal>(s.theta, lane)),
        j_inv(load33<V, kPrincipal>(s.j_inv, lane)),
        J(load33<V, kPrincipal>(s.J, lane)),
        w0(vload<V>(&s.w0[lane])),
        w0sq(vload<V>(&s.w0sq[lane])),
        plus_3w0sq(vload<V>(&s.plus_3w0sq[lane])),
        lambda(vload<V>(&s.lambda[lane])),
        kd(vload<V>(&s.kd[lane])),
        p(load3<V>(s.p, lane)),
        q(load3<V>(s.q, lane)),
        m(load3<V>(s.m, lane)),
        n(load3<V>(s.n, lane)),
        gyro(kPrincipal ? load3<V>(s.gyro, lane) : V3<V>{V(0.0), V(0.0), V(0.0)}) {}

  // The law's torque M (dynamics/closed_loop.hpp, law_torque): the seed's common terms
  // −3ω0² α×Θ̂n + ω0² β×Θ̂m + λ m×β = α×p + β×q and the law's damping.
  template <Law kLaw>
  [[gnu::always_inline]] V3<V> torque(const V3<V>& w1, const V3<V>& a, const V3<V>& b) const {
    V3<V> M = cross(a, p) + cross(b, q);  // the products fused inside each cross product
    if constexpr (kLaw == Law::full_state) {
      M = fma3(V(-kd), w1, M);  // (1.4): −kd ω1
    } else {
      static_assert(kLaw == Law::rate_free, "lane kernels exist for laws (1.4) and (1.21)");
      M = fma3(kd, cross(b, cross(b, w1)), M);  // (1.21): kd β×β', β' = β×ω1
    }
    return M;
  }

  // dx/dt of the rigid plant on its circular orbit (dynamics/closed_loop.hpp, RigidLoopSystem):
  // Θω1' = M − ω×Θω + 3ω0² α×Θα − ω0Θ(β×ω1), α' = α×ω1, β' = β×ω1.
  // `torque`, if given, receives M at x.
  template <Law kLaw>
  [[gnu::always_inline]] void rhs(const V* x, V* dx, V3<V>* torque = nullptr) const {
    const V3<V> w1{x[0], x[1], x[2]}, a{x[3], x[4], x[5]}, b{x[6], x[7], x[8]};
    const V3<V> M = this->template torque<kLaw>(w1, a, b);
    if (torque != nullptr) *torque = M;
    const V3<V> b_cross_w1 = cross(b, w1);
    const V3<V> w = fma3(w0, b, w1);
    V3<V> r;
    if constexpr (kPrincipal) {
      const V3<V> aa{a.y * a.z, a.z * a.x, a.x * a.y};
      const V3<V> g{vfms(w.y, w.z, plus_3w0sq * aa.x), vfms(w.z, w.x, plus_3w0sq * aa.y),
                    vfms(w.x, w.y, plus_3w0sq * aa.z)};  // ωω − 3ω0² αα
      r = fma3(gyro, g, M);
    } else {
      r = (M - cross(w, theta * w)) + plus_3w0sq * cross(a, theta * a);
    }
    const V3<V> w1_dot = fma3(V(-w0), b_cross_w1, j_inv * r);
    const V3<V> a_dot = cross(a, w1);
    dx[0] = w1_dot.x, dx[1] = w1_dot.y, dx[2] = w1_dot.z;
    dx[3] = a_dot.x, dx[4] = a_dot.y, dx[5] = a_dot.z;
    dx[6] = b_cross_w1.x, dx[7] = b_cross_w1.y, dx[8] = b_cross_w1.z;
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
  static constexpr bool kHairerControl = false;  // odeint's rule, as for odeint's dopri5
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
  static constexpr int kRhsPerStep = 12;        // 11 stages and the derivative at the step's end
  static constexpr bool kHairerControl = true;  // DOP853's controller (run/dop853.hpp)
};

template <class Tab>
constexpr double coef_a(std::size_t s, std::size_t j) {
  if constexpr (std::is_same_v<Tab, Dop853Tableau>)
    return dop853::a[s][j];
  else
    return Tab::a[s][j];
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
template <class V, std::size_t N, class Wt, std::size_t... J>
[[gnu::always_inline]] inline V weighted(const V (&k)[N][9], std::size_t i, Wt /*weights*/,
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
// M_end there, and the error estimate xerr (per component, before scaling).
template <class Tab, Law kLaw, class V, bool kPrincipal>
[[gnu::always_inline]] inline void rk_step(const Loop<V, kPrincipal>& f, const V* x, const V* k1,
                                           const V& dt, V* xn, V* kn, V3<V>& M_end, V* xerr) {
  constexpr std::size_t S = Tab::kStages;
  V k[S][9];
  _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) k[0][i] = k1[i];
  [&]<std::size_t... Ss>(std::index_sequence<Ss...>) __attribute__((always_inline)) {
    (([&]() __attribute__((always_inline)) {
       constexpr std::size_t s = Ss + 1;
       V tmp[9];
       _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) tmp[i] =
           vfma(dt, weighted(k, i, StageWeights<Tab, s>{}, std::make_index_sequence<s>{}), x[i]);
       f.template rhs<kLaw>(tmp, k[s], Tab::kFsal && s == S - 1 ? &M_end : nullptr);
       if constexpr (Tab::kFsal && s == S - 1)
         _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) xn[i] =
             tmp[i];  // the last stage is at the end
     }()),
     ...);
  }
  (std::make_index_sequence<S - 1>{});
  if constexpr (Tab::kFsal) {
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) kn[i] = k[S - 1][i];
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) xerr[i] =
        dt * weighted(k, i, Dopri5E{}, std::make_index_sequence<S>{});
  } else {
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) xn[i] =
        vfma(dt, weighted(k, i, Dop853B{}, std::make_index_sequence<S>{}), x[i]);
    f.template rhs<kLaw>(xn, kn, &M_end);
    // err = err5 · ‖err5‖ / √(‖err5‖² + 0.01 ‖err3‖²) (run/dop853.hpp).
    V s5[9], n5(0.0), n3(0.0);
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) {
      s5[i] = weighted(k, i, Dop853E5{}, std::make_index_sequence<S>{});
      const V s3 = weighted(k, i, Dop853E3{}, std::make_index_sequence<S>{});
      n5 = vfma(s5[i], s5[i], n5);
      n3 = vfma(s3, s3, n3);
    }
    const V den = vsqrt(vfma(V(0.01), n3, n5));
    const V factor = vselect<V>(den > V(0.0), vsqrt(n5) / den, V(1.0));
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) xerr[i] = dt * s5[i] * factor;
  }
}

// The quiet steps of the lanes that take them (Slots, "Quiet steps"): an accepted step with a
// usable next step size that ends before the horizon and stays within the monitor's quiet
// bounds (Monitor::quiet_bounds), or a rejected one whose shrunk step stays usable, when no
// check of the guarded loop is due (quiet_left). The lane's time, step size, counters and
// running quantities move on exactly as the driver's after() and prepare(), the monitor's
// observe_parts and ActuatorStats::step_parts would move them; every other active lane is
// flagged an event. The driver's step-by-step path (every step an event) is the reference:
// tests/run/test_lanes.cpp checks that both give the same bits.
template <class V, bool kHairer, std::size_t W, class M>
[[gnu::always_inline]] inline void quiet_step(Slots<W>& s, std::size_t lane, const M& accepted,
                                              const V& err, const V& dt, const V& dt_accept,
                                              const V& dt_reject, const V& rate, const V& drift,
                                              const V& sn, const V& cn, const V& sm, const V& cm,
                                              const V& lyapunov, const V& torque_norm,
                                              const V3<V>& torque_abs) {
  const V zero(0.0), one(1.0);
  const auto usable = [&](const V& h) __attribute__((always_inline)) {
    return h > zero && is_finite(h);
  };
  const V t0 = vload<V>(&s.t[lane]);
  const V t1 = t0 + dt;
  const V t_final = vload<V>(&s.t_final[lane]), max_step = vload<V>(&s.max_step[lane]);
  const V quiet_left = vload<V>(&s.quiet_left[lane]);
  const V was_rejected = vload<V>(&s.rejected[lane]);
  const auto may = (vload<V>(&s.quiet_ok[lane]) != zero) && quiet_left > V(0.5);
  // DOP853's controller does not grow the step that follows a rejection (the driver's after()).
  V dt_next = dt_accept;
  if constexpr (kHairer) dt_next = vselect<V>(was_rejected != zero, vmin(dt_accept, dt), dt_accept);

  // ToleranceTest::side of each error: −1 surely inside (neg), +1 surely outside (pos), else
  // undecided; the parts of a finite state are finite unless they overflow, which is undecided.
  const V lo = vload<V>(&s.tan_lo[lane]), hi = vload<V>(&s.tan_hi[lane]);
  const auto side = [&](const V& sv, const V& cv) __attribute__((always_inline)) {
    const auto finite = is_finite(sv) && is_finite(cv) && sv >= zero;
    const auto c_pos = cv > zero;
    return std::pair(finite && c_pos && sv < cv * lo,
                     finite && ((c_pos && sv > cv * hi) || (!c_pos && (cv < zero || sv > zero))));
  };
  const auto [neg_n, pos_n] = side(sn, cn);
  const auto [neg_m, pos_m] = side(sm, cm);
  const auto inside = neg_n && neg_m;
  const auto outside = (pos_n || pos_m) && (neg_n || pos_n) && (neg_m || pos_m);
  const auto was_inside = vload<V>(&s.was_inside[lane]) != zero;
  const auto at_rest = vload<V>(&s.at_rest[lane]) != zero;
  const auto rest_now = rate < vload<V>(&s.rate_tol[lane]);
  const auto monitor_ok = ((was_inside && inside) || (!was_inside && outside)) &&
                          ((at_rest && rest_now) || (!at_rest && !rest_now)) &&
                          rate <= vload<V>(&s.rate_bound[lane]) &&
                          !(was_inside && lyapunov < vload<V>(&s.cert_level[lane])) &&
                          !(t1 - vload<V>(&s.rest_since[lane]) >= vload<V>(&s.dwell[lane]));
  // The guarded loop's after() and prepare() of an accepted step and of a rejected one.
  const auto take = may && accepted && usable(dt_next) && t1 < t_final && monitor_ok;
  const auto reject =
      may && err > one && dt_reject >= vload<V>(&s.min_step[lane]) && is_finite(dt_reject);
  const auto quiet = take || reject;

  const auto update = [&](double* p, const auto& mask, const V& v) __attribute__((always_inline)) {
    vstore(p, vselect<V>(mask, v, vload<V>(p)));
  };
  // prepare(): dt = min(dt, max_step, t_final − t).
  update(&s.dt[lane], quiet,
         vselect<V>(take, vmin(vmin(dt_next, max_step), t_final - t1),
                    vmin(vmin(dt_reject, max_step), t_final - t0)));
  update(&s.t[lane], take, t1);
  update(&s.rejected[lane], quiet, vselect<V>(take, zero, one));
  update(&s.quiet_left[lane], quiet, quiet_left - one);
  update(&s.quiet_attempts[lane], quiet, vload<V>(&s.quiet_attempts[lane]) + one);
  update(&s.quiet_steps[lane], take, vload<V>(&s.quiet_steps[lane]) + one);
  // ActuatorStats::step_parts over [t0, t1].
  const V half_h = V(0.5) * (t1 - t0);
  const V nl = vload<V>(&s.left_norm[lane]);
  update(&s.effort[lane], take, vload<V>(&s.effort[lane]) + half_h * (nl + torque_norm));
  update(&s.square[lane], take,
         vload<V>(&s.square[lane]) + half_h * (nl * nl + torque_norm * torque_norm));
  update(&s.torque_peak[0][lane], take, vmax(vload<V>(&s.torque_peak[0][lane]), torque_abs.x));
  update(&s.torque_peak[1][lane], take, vmax(vload<V>(&s.torque_peak[1][lane]), torque_abs.y));
  update(&s.torque_peak[2][lane], take, vmax(vload<V>(&s.torque_peak[2][lane]), torque_abs.z));
  update(&s.left_norm[lane], take, torque_norm);
  // Monitor::observe_parts.
  update(&s.drift_max[lane], take, vmax(vload<V>(&s.drift_max[lane]), drift));
  update(&s.rate_max[lane], take, vmax(vload<V>(&s.rate_max[lane]), rate));
  update(&s.last_above[lane], take && !was_inside, t1);
  update(&s.e_last[0][lane], take, sn);
  update(&s.e_last[1][lane], take, cn);
  update(&s.e_last[2][lane], take, sm);
  update(&s.e_last[3][lane], take, cm);
  // The window's point, staged; NaN in a row that holds none of the lane's.
  vstore(&s.stage_t[s.row][lane],
         vselect<V>(take, t1, V(std::numeric_limits<double>::quiet_NaN())));
  vstore(&s.stage_e[s.row][0][lane], sn);
  vstore(&s.stage_e[s.row][1][lane], cn);
  vstore(&s.stage_e[s.row][2][lane], sm);
  vstore(&s.stage_e[s.row][3][lane], cm);
  vstore(&s.event[lane], vselect<V>(quiet, zero, one));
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
template <class V, Law kLaw, class Tab, bool kPrincipal, std::size_t W>
void step_lanes(Slots<W>& s) {
  constexpr std::size_t kV = width_of<V>();
  static_assert(W % kV == 0);
  for (std::size_t lane = 0; lane < W; lane += kV) {
    const Loop<V, kPrincipal> f(s, lane);
    V x[9], k1[9], xn[9], kn[9], xerr[9];
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) {
      x[i] = vload<V>(&s.x[i][lane]);
      k1[i] = vload<V>(&s.k[i][lane]);
    }
    const V dt = vload<V>(&s.dt[lane]);
    V3<V> M;  // the torque at the end state, for the actuator statistics
    rk_step<Tab, kLaw>(f, x, k1, dt, xn, kn, M, xerr);

    const V atol = vload<V>(&s.atol[lane]), rtol = vload<V>(&s.rtol[lane]);
    const V abs_dt = vabs(dt);
    // The largest ratio num_i / den_i, found by comparing cross products (num_i den < num den_i)
    // and divided once: one division instead of nine. A NaN ratio never wins, as in odeint's
    // maximum.
    V num(0.0), den(1.0), fin(1.0);
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) {
      const V num_i = vabs(xerr[i]);
      const V den_i = vfma(rtol, vfma(abs_dt, vabs(k1[i]), vabs(x[i])), atol);
      const auto larger = num * den_i < num_i * den;
      num = vselect<V>(larger, num_i, num);
      den = vselect<V>(larger, den_i, den);
      fin = fin * finite01(xn[i]);
    }
    const V err = num / den;
    // The accepted lanes move on (the driver, run/lanes.cpp, accepts by the same rule).
    const auto accepted =
        (vload<V>(&s.integrating[lane]) != V(0.0)) && !(err > V(1.0)) && (fin != V(0.0));
    _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) {
      vstore(&s.xp[i][lane], x[i]);
      vstore(&s.kp[i][lane], k1[i]);
      vstore(&s.x[i][lane], vselect<V>(accepted, xn[i], x[i]));
      vstore(&s.k[i][lane], vselect<V>(accepted, kn[i], k1[i]));
    }
    vstore(&s.err[lane], err);
    vstore(&s.finite[lane], fin);
    V dt_accept;
    if constexpr (Tab::kHairerControl) {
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

    // The monitor's quantities at the end state (run/monitor.hpp).
    const V3<V> w1{xn[0], xn[1], xn[2]}, a{xn[3], xn[4], xn[5]}, b{xn[6], xn[7], xn[8]};
    const V one(1.0);
    const V drift =
        vmax(vmax(vabs(vsqrt(dot(a, a)) - one), vabs(vsqrt(dot(b, b)) - one)), vabs(dot(a, b)));
    const V rate = vsqrt(dot(w1, w1));
    vstore(&s.drift[lane], drift);
    vstore(&s.rate[lane], rate);
    const V3<V> axn = cross(a, f.n), bxm = cross(b, f.m);
    const V sn = vsqrt(dot(axn, axn)), cn = dot(a, f.n);
    const V sm = vsqrt(dot(bxm, bxm)), cm = dot(b, f.m);
    vstore(&s.sn[lane], sn);
    vstore(&s.cn[lane], cn);
    vstore(&s.sm[lane], sm);
    vstore(&s.cm[lane], cm);
    // V = ½ ω1ᵀJω1 + U, 2U = 3ω0²(α−n)ᵀΘ(α−n) − ω0²(β−m)ᵀΘ(β−m) + λ|β−m|², needed only by
    // a lane with a certificate whose errors may both be inside the tolerance (run/monitor.hpp
    // asks for V only then): skipped when no lane is such; NaN then.
    const V t_out = vload<V>(&s.tan_outside[lane]);
    const auto may_need_V =
        (vload<V>(&s.has_certificate[lane]) != V(0.0)) && !(sn > cn * t_out) && !(sm > cm * t_out);
    V lyapunov(std::numeric_limits<double>::quiet_NaN());
    if (any_of(may_need_V)) {
      const V3<V> da = a - f.n, db = b - f.m;
      const V U =
          V(0.5) * ((f.plus_3w0sq * dot(da, f.theta * da) - f.w0sq * dot(db, f.theta * db)) +
                    f.lambda * dot(db, db));
      lyapunov = V(0.5) * dot(w1, f.J * w1) + U;
    }
    vstore(&s.V[lane], lyapunov);
    const V torque_norm = vsqrt(dot(M, M));
    const V3<V> torque_abs{vabs(M.x), vabs(M.y), vabs(M.z)};
    vstore(&s.torque_norm[lane], torque_norm);
    vstore(&s.torque_abs[0][lane], torque_abs.x);
    vstore(&s.torque_abs[1][lane], torque_abs.y);
    vstore(&s.torque_abs[2][lane], torque_abs.z);

    // dt_reject from the slot: a dopri5 lane that is not rejected may not have computed it.
    quiet_step<V, Tab::kHairerControl>(s, lane, accepted, err, dt, dt_accept,
                                       vload<V>(&s.dt_reject[lane]), rate, drift, sn, cn, sm, cm,
                                       lyapunov, torque_norm, torque_abs);
  }
}

// The derivative at x of one lane's loop, by the same arithmetic as the steps (a run's first
// derivative, computed when the run enters its lane).
template <Law kLaw, bool kPrincipal, std::size_t W>
void derivative_of_lane(const Slots<W>& s, std::size_t lane, double* dx) {
  const Loop<double, kPrincipal> f(s, lane);
  double x[9];
  _Pragma("GCC unroll 9") for (std::size_t i = 0; i < 9; ++i) x[i] = s.x[i][lane];
  f.template rhs<kLaw>(x, dx);
}

// The kernel of `k` over the lane value V (W doubles): each unit's step_fn_* (lane_arch.hpp).
template <class V, std::size_t W>
lanes::StepFn<W> step_fn_for(const lanes::Kind& k) {
  const auto pick = [&]<Law kLaw>() -> lanes::StepFn<W> {
    if (k.pair == lanes::Pair::dopri5)
      return k.principal ? &step_lanes<V, kLaw, Dopri5Tableau, true, W>
                         : &step_lanes<V, kLaw, Dopri5Tableau, false, W>;
    return k.principal ? &step_lanes<V, kLaw, Dop853Tableau, true, W>
                       : &step_lanes<V, kLaw, Dop853Tableau, false, W>;
  };
  return k.law == Law::full_state ? pick.template operator()<Law::full_state>()
                                  : pick.template operator()<Law::rate_free>();
}

}  // namespace basin::BASIN_LANE_NS
