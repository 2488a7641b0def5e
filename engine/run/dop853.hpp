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

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <utility>

#include "run/dop853_tableau.hpp"
#include "run/odeint.hpp"

namespace basin {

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

namespace basin {

// DOP853's own step-size controller (Hairer's code DOP853: safety 0.9, exponent 1/8, the factor
// within [1/3, 6], no growth on the step after a rejection) in odeint's StepAdjuster interface;
// the lane kernels use the same rule (run/lane_kernel.hpp). odeint's default adjuster does not
// change the step for errors in [0.5, 1] and so rejects more often.
class Dop853StepAdjuster {
 public:
  using time_type = double;
  using value_type = double;
  explicit Dop853StepAdjuster(double max_dt = 0.0) : max_dt_(max_dt) {}

  double decrease_step(double dt, double error, int /*error_order*/) {
    rejected_ = true;
    return dt * std::max(1.0 / 3.0, 0.9 * std::pow(error, -0.125));
  }
  double increase_step(double dt, double error, int /*stepper_order*/) {
    double f = std::min(6.0, std::max(1.0 / 3.0, 0.9 * std::pow(error, -0.125)));
    if (rejected_) f = std::min(f, 1.0);
    rejected_ = false;
    return dt * f;
  }
  bool check_step_size_limit(double dt) const { return max_dt_ == 0.0 || std::abs(dt) <= max_dt_; }
  double get_max_dt() const { return max_dt_; }

 private:
  double max_dt_;
  bool rejected_ = false;
};

}  // namespace basin

// make_controlled(atol, rtol, Dop853<X>()) builds odeint's controlled stepper around it, with
// odeint's error norm and DOP853's controller.
namespace boost::numeric::odeint {
template <class X>
using Dop853Controlled =
    controlled_runge_kutta<basin::Dop853<X>,
                           default_error_checker<double, array_algebra, default_operations>,
                           basin::Dop853StepAdjuster>;
template <class X>
struct get_controller<basin::Dop853<X>> {
  using type = Dop853Controlled<X>;
};
template <class X>
struct controller_factory<basin::Dop853<X>, Dop853Controlled<X>> {
  using error_checker_type = default_error_checker<double, array_algebra, default_operations>;
  Dop853Controlled<X> operator()(double abs_error, double rel_error,
                                 const basin::Dop853<X>& stepper) {
    return Dop853Controlled<X>(error_checker_type(abs_error, rel_error),
                               basin::Dop853StepAdjuster(), stepper);
  }
  Dop853Controlled<X> operator()(double abs_error, double rel_error, double max_dt,
                                 const basin::Dop853<X>& stepper) {
    return Dop853Controlled<X>(error_checker_type(abs_error, rel_error),
                               basin::Dop853StepAdjuster(max_dt), stepper);
  }
};
}  // namespace boost::numeric::odeint
