// The registry of integration methods: each Method keyword of model/keywords.hpp and the
// odeint stepper that implements it. `with_adaptive_method` turns the run-time Method into the
// stepper type once per run.
//
// To add an adaptive method: add its enumerator and name to model/keywords.hpp and a row to
// `AdaptiveSteppers` (any odeint error stepper for State works with the guarded loop of
// run.cpp). A fixed-step method needs its own loop, like rk4's.
#pragma once

#include <cstddef>
#include <tuple>
#include <utility>

#include "dynamics/state.hpp"
#include "model/keywords.hpp"
#include "run/odeint.hpp"

namespace basin {

template <Method M, class Stepper>
struct AdaptiveMethod {
  static constexpr Method id = M;
  using stepper = Stepper;
};

using AdaptiveSteppers = std::tuple<
    AdaptiveMethod<Method::dopri5, boost::numeric::odeint::runge_kutta_dopri5<State>>,
    AdaptiveMethod<Method::rkf78, boost::numeric::odeint::runge_kutta_fehlberg78<State>>,
    AdaptiveMethod<Method::cash_karp54, boost::numeric::odeint::runge_kutta_cash_karp54<State>>>;

// The fixed-step methods, which run.cpp integrates with their own loop.
inline constexpr bool is_fixed_step(Method m) {
  return m == Method::rk4;
}

// Every Method keyword is either adaptive (a row above) or fixed-step.
static_assert(std::tuple_size_v<AdaptiveSteppers> + 1 == keywords<Method>().size(),
              "every Method keyword needs a stepper in run/steppers.hpp");

// Calls f(AdaptiveMethod<...>{}) for the adaptive method `id`; returns false when `id` is not
// adaptive.
template <class F>
bool with_adaptive_method(Method id, F&& f) {
  return [&]<std::size_t... I>(std::index_sequence<I...>) {
    return ((std::tuple_element_t<I, AdaptiveSteppers>::id == id
                 ? (f(std::tuple_element_t<I, AdaptiveSteppers>{}), true)
                 : false) ||
            ...);
  }
  (std::make_index_sequence<std::tuple_size_v<AdaptiveSteppers>>{});
}

}  // namespace basin
