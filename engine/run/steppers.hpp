// The registry of integration methods: each Method keyword of model/keywords.hpp and the
// odeint stepper that implements it. `with_adaptive_method` turns the run-time Method into the
// stepper type once per run.
//
// To add an adaptive method: add its enumerator and name to model/keywords.hpp and a row to
// `AdaptiveSteppers`: a template alias of the stepper over the state type X (State, or the
// RigidState of rigid circular loops); any odeint error stepper works with the guarded loop of
// run.cpp. A fixed-step method needs its own loop, like rk4's. Then measure it against the
// others (`basin_bench --method-table`) and update auto_method and docs/PERFORMANCE.md if it
// wins somewhere.
#pragma once

#include <algorithm>
#include <cstddef>
#include <tuple>
#include <utility>

#include "dynamics/state.hpp"
#include "model/keywords.hpp"
#include "run/dop853.hpp"
#include "run/odeint.hpp"

namespace basin {

// The loosest tolerance at which auto_method chooses dop853 (docs/PERFORMANCE.md).
inline constexpr double kAutoDop853UpTo = 1e-3;

// A method's stepper for any state type X (State, or the RigidState of rigid circular loops).
template <Method M, template <class X> class Stepper>
struct AdaptiveMethod {
  static constexpr Method id = M;
  template <class X>
  using stepper_for = Stepper<X>;
  using stepper = Stepper<State>;
};

template <class X>
using Dopri5 = boost::numeric::odeint::runge_kutta_dopri5<X>;
template <class X>
using Rkf78 = boost::numeric::odeint::runge_kutta_fehlberg78<X>;
template <class X>
using CashKarp54 = boost::numeric::odeint::runge_kutta_cash_karp54<X>;

using AdaptiveSteppers =
    std::tuple<AdaptiveMethod<Method::dopri5, Dopri5>, AdaptiveMethod<Method::rkf78, Rkf78>,
               AdaptiveMethod<Method::cash_karp54, CashKarp54>,
               AdaptiveMethod<Method::dop853, Dop853>>;

// The fixed-step methods, which run.cpp integrates with their own loop.
inline constexpr bool is_fixed_step(Method m) {
  return m == Method::rk4;
}

// `auto` names no stepper of its own (auto_method below chooses one).
inline constexpr bool is_stepper(Method m) {
  return m != Method::auto_;
}

// Every Method keyword is adaptive (a row above), fixed-step, or auto.
static_assert(std::tuple_size_v<AdaptiveSteppers> + 2 == keywords<Method>().size(),
              "every Method keyword needs a stepper in run/steppers.hpp");

// The stepper `method = "auto"` uses: a pure function of the tolerances, the law and the plant
// kind (so a replay chooses the same), from the measured table of docs/PERFORMANCE.md
// (`basin_bench --method-table`: integrate_run with early stop on the reference case). From
// rtol 1e-3 down to 1e-13 dop853 needs the fewest right-hand sides of all methods and is as
// fast as rkf78 or faster (dopri5 and cash_karp54 lose by 1.3–6x from 1e-6 down); above 1e-3,
// which the table does not cover, it keeps dopri5. The law and the plant kind do not change the
// ranking in the measurements made so far (they change the cost of a right-hand side, which all
// methods pay alike), so they are arguments for rows a future measurement may add.
inline Method auto_method(double rtol, double atol, Law /*law*/, bool /*rigid_circular*/) {
  const double tol = std::max(rtol, atol);  // the tolerance that binds for unit-size states
  return tol > kAutoDop853UpTo ? Method::dopri5 : Method::dop853;
}

// The method a run integrates with: `method`, or auto_method's choice for `auto`.
inline Method resolved_method(Method method, double rtol, double atol, Law law,
                              bool rigid_circular) {
  return method == Method::auto_ ? auto_method(rtol, atol, law, rigid_circular) : method;
}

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
