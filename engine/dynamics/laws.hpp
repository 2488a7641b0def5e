// The registry of control laws. Each law is one type in dynamics/laws/ (its torque, its
// Lyapunov rate, and whether the V-certificate and the potential-based equilibrium analysis
// apply to it); this list is the only place that names them all. `with_law` turns the run-time
// Law of a config into the law type once per run, so no right-hand side switches on it.
//
// To add a law: write dynamics/laws/NAME.hpp after the model of full_state.hpp, add its
// enumerator and name to model/keywords.hpp, and add the type to `AllLaws` below.
#pragma once

#include <cstddef>
#include <tuple>
#include <type_traits>
#include <utility>

#include "dynamics/laws/full_state.hpp"
#include "dynamics/laws/gyrostat.hpp"
#include "dynamics/laws/quaternion_pd.hpp"
#include "dynamics/laws/rate_free.hpp"
#include "model/keywords.hpp"

namespace basin {

using AllLaws = std::tuple<FullStateLaw, RateFreeLaw, GyrostatLaw, QuaternionPdLaw>;

// Every keyword of model/keywords.hpp has exactly one law type, and in the same order.
static_assert(std::tuple_size_v<AllLaws> == keywords<Law>().size(),
              "every Law keyword needs its type in AllLaws");
namespace detail {
template <std::size_t... I>
constexpr bool laws_match_keywords(std::index_sequence<I...>) {
  return ((std::tuple_element_t<I, AllLaws>::id == keywords<Law>()[I].value) && ...);
}
}  // namespace detail
static_assert(detail::laws_match_keywords(std::make_index_sequence<std::tuple_size_v<AllLaws>>{}),
              "AllLaws must list the law types in the order of keywords<Law>()");

// Calls f(LawType{}) for the law `id` and returns its result.
template <class F>
decltype(auto) with_law(Law id, F&& f) {
  return [&]<std::size_t... I>(std::index_sequence<I...>)->decltype(auto) {
    using R = decltype(f(FullStateLaw{}));
    if constexpr (std::is_void_v<R>) {
      ((std::tuple_element_t<I, AllLaws>::id == id ? (f(std::tuple_element_t<I, AllLaws>{}), true)
                                                   : false) ||
       ...);
    } else {
      R result{};
      ((std::tuple_element_t<I, AllLaws>::id == id
            ? (result = f(std::tuple_element_t<I, AllLaws>{}), true)
            : false) ||
       ...);
      return result;
    }
  }
  (std::make_index_sequence<std::tuple_size_v<AllLaws>>{});
}

// The static properties of a law, for code that only has its run-time id.
struct LawTraits {
  const char* equation;
  bool needs_wheels, has_lyapunov, certificate, potential_equilibria, measures_beta_rate;
  bool continuous;     // a continuous feedback (Morse theory applies to its rest points)
  bool drives_wheels;  // it may control a gyrostat plant (its wheels realise its torque)
};
inline LawTraits law_traits(Law id) {
  return with_law(id, []<class L>(L) {
    return LawTraits{L::equation,    L::needs_wheels,         L::has_lyapunov,
                     L::certificate, L::potential_equilibria, L::measures_beta_rate,
                     L::kContinuous, L::drives_wheels};
  });
}

}  // namespace basin
