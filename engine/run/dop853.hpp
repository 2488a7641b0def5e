// The explicit Runge–Kutta pair DOP853 of Dormand and Prince as an odeint error stepper: order 8
// with 12 stages, and the error estimator of Hairer, Nørsett and Wanner that combines the
// embedded 5th- and 3rd-order estimates ("Solving Ordinary Differential Equations I", 2nd ed.,
// Springer 1993, §II.10; coefficients of their code DOP853):
//   err = err5 · ‖err5‖ / √(‖err5‖² + 0.01 ‖err3‖²)      (2-norms over the components)
// which is O(h⁸), so the step adjuster treats the pair as an 8(7) method. Hairer forms the
// ratio with norms scaled by the tolerances; here the ratio is formed from the unscaled
// estimates (a stepper does not know the tolerances) and the vector err then goes through
// odeint's per-component scaling as any other error estimate. (A per-component combination,
// tried first, is not O(h⁸): a component whose err3 happens to vanish keeps its err5 = O(h⁶).)
//
// It derives from odeint's explicit_error_stepper_base (the base of explicit_error_generic_rk),
// so make_controlled, do_step and try_step work as for odeint's own steppers. The stages are
// written out for std::array states (State and RigidState); every operation is per component.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <utility>

#include "run/odeint.hpp"

namespace basin {

namespace dop853 {

inline constexpr std::size_t kStages = 12;

// The nodes c_i, the stage coefficients a_ij (row i, j < i), the weights b_i and the two error
// weight vectors (b − b̂5 and b − b̂3), as published.
inline constexpr std::array<double, kStages> c = {0.0,
                                                  0.526001519587677318785587544488e-01,
                                                  0.789002279381515978178381316732e-01,
                                                  0.118350341907227396726757197510,
                                                  0.281649658092772603273242802490,
                                                  0.333333333333333333333333333333,
                                                  0.25,
                                                  0.307692307692307692307692307692,
                                                  0.651282051282051282051282051282,
                                                  0.6,
                                                  0.857142857142857142857142857142,
                                                  1.0};

inline constexpr double a[kStages][kStages] = {
    {},
    {5.26001519587677318785587544488e-2},
    {1.97250569845378994544595329183e-2, 5.91751709536136983633785987549e-2},
    {2.95875854768068491816892993775e-2, 0.0, 8.87627564304205475450678981324e-2},
    {2.41365134159266685502369798665e-1, 0.0, -8.84549479328286085344864962717e-1,
     9.24834003261792003115737966543e-1},
    {3.7037037037037037037037037037e-2, 0.0, 0.0, 1.70828608729473871279604482173e-1,
     1.25467687566822425016691814123e-1},
    {3.7109375e-2, 0.0, 0.0, 1.70252211019544039314978060272e-1, 6.02165389804559606850219397283e-2,
     -1.7578125e-2},
    {3.70920001185047927108779319836e-2, 0.0, 0.0, 1.70383925712239993810214054705e-1,
     1.07262030446373284651809199168e-1, -1.53194377486244017527936158236e-2,
     8.27378916381402288758473766002e-3},
    {6.24110958716075717114429577812e-1, 0.0, 0.0, -3.36089262944694129406857109825,
     -8.68219346841726006818189891453e-1, 2.75920996994467083049415600797e1,
     2.01540675504778934086186788979e1, -4.34898841810699588477366255144e1},
    {4.77662536438264365890433908527e-1, 0.0, 0.0, -2.48811461997166764192642586468,
     -5.90290826836842996371446475743e-1, 2.12300514481811942347288949897e1,
     1.52792336328824235832596922938e1, -3.32882109689848629194453265587e1,
     -2.03312017085086261358222928593e-2},
    {-9.3714243008598732571704021658e-1, 0.0, 0.0, 5.18637242884406370830023853209,
     1.09143734899672957818500254654, -8.14978701074692612513997267357,
     -1.85200656599969598641566180701e1, 2.27394870993505042818970056734e1,
     2.49360555267965238987089396762, -3.0467644718982195003823669022},
    {2.27331014751653820792359768449, 0.0, 0.0, -1.05344954667372501984066689879e1,
     -2.00087205822486249909675718444, -1.79589318631187989172765950534e1,
     2.79488845294199600508499808837e1, -2.85899827713502369474065508674,
     -8.87285693353062954433549289258, 1.23605671757943030647266201528e1,
     6.43392746015763530355970484046e-1}};

inline constexpr std::array<double, kStages> b = {5.42937341165687622380535766363e-2,
                                                  0.0,
                                                  0.0,
                                                  0.0,
                                                  0.0,
                                                  4.45031289275240888144113950566,
                                                  1.89151789931450038304281599044,
                                                  -5.8012039600105847814672114227,
                                                  3.1116436695781989440891606237e-1,
                                                  -1.52160949662516078556178806805e-1,
                                                  2.01365400804030348374776537501e-1,
                                                  4.47106157277725905176885569043e-2};

// b − b̂5.
inline constexpr std::array<double, kStages> e5 = {0.1312004499419488073250102996e-1,
                                                   0.0,
                                                   0.0,
                                                   0.0,
                                                   0.0,
                                                   -0.1225156446376204440720569753e1,
                                                   -0.4957589496572501915214079952,
                                                   0.1664377182454986536961530415e1,
                                                   -0.3503288487499736816886487290,
                                                   0.3341791187130174790297318841,
                                                   0.8192320648511571246570742613e-1,
                                                   -0.2235530786388629525884427845e-1};

// b − b̂3: b̂3 has the weights 0.244094488188976377952755905512 (stage 1),
// 0.733846688281611857341361741547 (stage 9) and 0.220588235294117647058823529412e-1 (stage 12).
inline constexpr std::array<double, kStages> e3 = {b[0] - 0.244094488188976377952755905512,
                                                   b[1],
                                                   b[2],
                                                   b[3],
                                                   b[4],
                                                   b[5],
                                                   b[6],
                                                   b[7],
                                                   b[8] - 0.733846688281611857341361741547,
                                                   b[9],
                                                   b[10],
                                                   b[11] - 0.220588235294117647058823529412e-1};

}  // namespace dop853

template <class X>
class Dop853
    : public boost::numeric::odeint::explicit_error_stepper_base<
          Dop853<X>, 8, 8, 7, X, double, X, double, boost::numeric::odeint::array_algebra,
          boost::numeric::odeint::default_operations, boost::numeric::odeint::initially_resizer> {
 public:
  using stepper_base_type = boost::numeric::odeint::explicit_error_stepper_base<
      Dop853<X>, 8, 8, 7, X, double, X, double, boost::numeric::odeint::array_algebra,
      boost::numeric::odeint::default_operations, boost::numeric::odeint::initially_resizer>;
  using typename stepper_base_type::time_type;

  // One step with the error estimate (the combined estimator above) in xerr.
  template <class System, class Err>
  void do_step_impl(System system, const X& in, const X& dxdt, time_type t, X& out, time_type dt,
                    Err& xerr) {
    do_step_impl(system, in, dxdt, t, out, dt);
    constexpr auto all = std::make_index_sequence<dop853::kStages>{};
    const X s5 = weighted<kE5>(all), s3 = weighted<kE3>(all);
    double n5 = 0.0, n3 = 0.0;
    for (std::size_t i = 0; i < in.size(); ++i) {
      n5 += s5[i] * s5[i];
      n3 += s3[i] * s3[i];
    }
    // ‖err5‖ / √(‖err5‖² + 0.01 ‖err3‖²): ~h² as h → 0 (err5 = O(h⁶), err3 = O(h⁴)).
    const double den = std::sqrt(n5 + 0.01 * n3);
    const double factor = den > 0.0 ? std::sqrt(n5) / den : 1.0;
    for (std::size_t i = 0; i < in.size(); ++i) xerr[i] = dt * s5[i] * factor;
  }

  // One step of the 8th-order solution.
  template <class System>
  void do_step_impl(System system, const X& in, const X& dxdt, time_type t, X& out, time_type dt) {
    k_[0] = dxdt;
    stages(system, in, t, dt, std::make_index_sequence<dop853::kStages - 1>{});
    const X sum = weighted<kB>(std::make_index_sequence<dop853::kStages>{});
    for (std::size_t i = 0; i < in.size(); ++i) out[i] = in[i] + dt * sum[i];
  }

  template <class StateIn>
  void adjust_size(const StateIn& x) {
    stepper_base_type::adjust_size(x);
  }

 private:
  enum Weights { kB, kE5, kE3 };
  static constexpr double weight(int w, std::size_t j) {
    return w == kB ? dop853::b[j] : w == kE5 ? dop853::e5[j] : dop853::e3[j];
  }

  // The stages 2..12: stage s + 1 at x + dt Σ_{j ≤ s} a_{s+1,j} k_j. Unrolled at compile time,
  // so the zero coefficients cost nothing.
  template <class System, std::size_t... S>
  void stages(System& system, const X& in, double t, double dt, std::index_sequence<S...>) {
    X tmp;
    ((stage<S + 1>(in, dt, tmp, std::make_index_sequence<S + 1>{}),
      system(tmp, k_[S + 1], t + dop853::c[S + 1] * dt)),
     ...);
  }
  template <std::size_t S, std::size_t... J>
  void stage(const X& in, double dt, X& tmp, std::index_sequence<J...>) const {
    for (std::size_t i = 0; i < in.size(); ++i) {
      double sum = 0.0;
      ((dop853::a[S][J] != 0.0 ? (sum += dop853::a[S][J] * k_[J][i], 0) : 0), ...);
      tmp[i] = in[i] + dt * sum;
    }
  }
  // Σ_j w_j k_j for the weights b, e5 or e3.
  template <int W, std::size_t... J>
  X weighted(std::index_sequence<J...>) const {
    X sum{};
    for (std::size_t i = 0; i < sum.size(); ++i)
      ((weight(W, J) != 0.0 ? (sum[i] += weight(W, J) * k_[J][i], 0) : 0), ...);
    return sum;
  }

  std::array<X, dop853::kStages> k_{};
};

}  // namespace basin

// make_controlled(atol, rtol, Dop853<X>()) builds odeint's controlled stepper around it.
namespace boost::numeric::odeint {
template <class X>
struct get_controller<basin::Dop853<X>> {
  using type = controlled_runge_kutta<basin::Dop853<X>>;
};
}  // namespace boost::numeric::odeint
