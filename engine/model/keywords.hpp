// Keyword enums and their names. Every enum that a user writes as a word (in a config, on the
// command line) or that a file stores as a code has exactly one {value, name} table here.
// Printing, parsing, the reader's list of allowed words and dispatch all read that table, so a
// value cannot be printable but unparsable, and an unknown word is an error everywhere.
//
// To add a keyword: add the enumerator and one row to its table. Dispatch code that switches
// over the enum (for example the law registry in dynamics/laws.hpp) static_asserts or tests
// that it covers every row.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace basin {

template <class E>
struct Keyword {
  E value;
  const char* name;
};

// The table of an enum E: specialise `keywords<E>()` to return a std::array of Keyword<E>.
template <class E>
constexpr auto keywords();

template <class E>
constexpr const char* name_of(E value) {
  for (const auto& k : keywords<E>())
    if (k.value == value) return k.name;
  return "?";
}

template <class E>
std::optional<E> parse_keyword(std::string_view word) {
  for (const auto& k : keywords<E>())
    if (word == k.name) return k.value;
  return std::nullopt;
}

template <class E>
std::vector<std::string> keyword_names() {
  std::vector<std::string> out;
  for (const auto& k : keywords<E>()) out.emplace_back(k.name);
  return out;
}

// Run outcomes: the code stored per run in /samples/outcome. Never renumber: stored files
// hold these codes. docs/MODEL.md#outcomes says when each is decided.
enum class Outcome : std::int32_t {
  converged = 0,
  spurious_equilibrium = 1,
  not_settled = 2,
  diverged = 3,
  integrator_failure = 4,
  timeout = 5,
  settled_off_target = 6,
  drifting = 7,
  settled_on_forced_orbit = 8,
};
template <>
constexpr auto keywords<Outcome>() {
  return std::array{Keyword<Outcome>{Outcome::converged, "converged"},
                    Keyword<Outcome>{Outcome::spurious_equilibrium, "spurious_equilibrium"},
                    Keyword<Outcome>{Outcome::not_settled, "not_settled"},
                    Keyword<Outcome>{Outcome::diverged, "diverged"},
                    Keyword<Outcome>{Outcome::integrator_failure, "integrator_failure"},
                    Keyword<Outcome>{Outcome::timeout, "timeout"},
                    Keyword<Outcome>{Outcome::settled_off_target, "settled_off_target"},
                    Keyword<Outcome>{Outcome::drifting, "drifting"},
                    Keyword<Outcome>{Outcome::settled_on_forced_orbit, "settled_on_forced_orbit"}};
}
inline constexpr int kOutcomeCount = static_cast<int>(keywords<Outcome>().size());
// The outcome codes a results file of format version `v` can hold (docs/RESULTS.md): 0..5 in
// format 1, 0..6 in formats 2 and 3, 0..8 from format 4 on. Tables with one column per outcome
// (/sweep/counts) have this many columns.
constexpr int outcome_count_of_format(long long v) {
  return v < 2 ? 6 : v < 4 ? 7 : kOutcomeCount;
}
// The name of a stored outcome code, "unknown" for a code no outcome has.
inline const char* outcome_name(int code) {
  for (const auto& k : keywords<Outcome>())
    if (static_cast<int>(k.value) == code) return k.name;
  return "unknown";
}
inline const char* outcome_name(Outcome o) {
  return outcome_name(static_cast<int>(o));
}

// Control laws (`control.law`). The implementation of each is one type in dynamics/laws/.
// The seed's three laws, and a textbook baseline to compare them with (quaternion_pd).
enum class Law : std::uint8_t { full_state = 0, rate_free = 1, gyrostat = 2, quaternion_pd = 3 };
template <>
constexpr auto keywords<Law>() {
  return std::array{
      Keyword<Law>{Law::full_state, "full_state"}, Keyword<Law>{Law::rate_free, "rate_free"},
      Keyword<Law>{Law::gyrostat, "gyrostat"}, Keyword<Law>{Law::quaternion_pd, "quaternion_pd"}};
}
inline const char* law_name(Law law) {
  return name_of(law);
}

// Integration methods (`integrator.method`). The steppers are registered in run/steppers.hpp;
// `auto` is no stepper: the run chooses one for its tolerance (run/steppers.hpp, auto_method).
enum class Method : std::uint8_t {
  dopri5 = 0,
  rkf78 = 1,
  cash_karp54 = 2,
  rk4 = 3,
  auto_ = 4,
  dop853 = 5
};
template <>
constexpr auto keywords<Method>() {
  return std::array{Keyword<Method>{Method::dopri5, "dopri5"},
                    Keyword<Method>{Method::rkf78, "rkf78"},
                    Keyword<Method>{Method::cash_karp54, "cash_karp54"},
                    Keyword<Method>{Method::rk4, "rk4"},
                    Keyword<Method>{Method::auto_, "auto"},
                    Keyword<Method>{Method::dop853, "dop853"}};
}
inline const char* method_name(Method m) {
  return name_of(m);
}

// How a run's convergence is judged (`convergence.rule`; docs/MODEL.md#outcomes): `auto` takes
// the window statistics for a loop that never rests exactly (sensor noise) or is periodically
// forced (an eccentric orbit, a periodic torque), and the instantaneous dwell rule otherwise.
enum class ConvergenceRule : std::uint8_t { auto_ = 0, instantaneous = 1, window = 2 };
template <>
constexpr auto keywords<ConvergenceRule>() {
  return std::array{Keyword<ConvergenceRule>{ConvergenceRule::auto_, "auto"},
                    Keyword<ConvergenceRule>{ConvergenceRule::instantaneous, "instantaneous"},
                    Keyword<ConvergenceRule>{ConvergenceRule::window, "window"}};
}

// Plant models (`plant.model`).
enum class PlantModel : std::uint8_t { rigid = 0, gyrostat = 1 };
template <>
constexpr auto keywords<PlantModel>() {
  return std::array{Keyword<PlantModel>{PlantModel::rigid, "rigid"},
                    Keyword<PlantModel>{PlantModel::gyrostat, "gyrostat"}};
}

// Distribution kinds of a parameter table (`dist = ...`); a bare number is `literal`, which
// has no word of its own.
enum class DistKind : std::uint8_t { literal, uniform, normal, lognormal, choice };
template <>
constexpr auto keywords<DistKind>() {
  return std::array{Keyword<DistKind>{DistKind::uniform, "uniform"},
                    Keyword<DistKind>{DistKind::normal, "normal"},
                    Keyword<DistKind>{DistKind::lognormal, "lognormal"},
                    Keyword<DistKind>{DistKind::choice, "choice"}};
}

// Initial attitude samplers (`initial.attitude`): "uniform", or a table with dist = "ball".
enum class AttitudeKind : std::uint8_t { uniform, ball };
template <>
constexpr auto keywords<AttitudeKind>() {
  return std::array{Keyword<AttitudeKind>{AttitudeKind::uniform, "uniform"},
                    Keyword<AttitudeKind>{AttitudeKind::ball, "ball"}};
}

// The controller's model of the inertia (`control.model_inertia`): the words; a vector or a
// distribution table is `given`, which has no word.
enum class ModelInertiaKind : std::uint8_t { exact, nominal, given };
template <>
constexpr auto keywords<ModelInertiaKind>() {
  return std::array{Keyword<ModelInertiaKind>{ModelInertiaKind::exact, "exact"},
                    Keyword<ModelInertiaKind>{ModelInertiaKind::nominal, "nominal"}};
}

// Parameters a [sweep] can vary. How each is applied is in study/sample.cpp (config_for_sweep),
// which switches over this enum without a default, so a new row that is not applied there
// fails to compile with -Werror=switch (and warns without it).
// `perturbation` is any scalar parameter a perturbation declares (perturb/), e.g.
// "actuator.torque_max": it is named by its key (SweepSpec::perturbation_key), not by a word of
// this table.
enum class SweepParameter : std::uint8_t {
  K,
  K_rel,
  kd,
  inertia_scale,
  omega0,
  perturbation,
  eccentricity,
  kp
};
template <>
constexpr auto keywords<SweepParameter>() {
  return std::array{Keyword<SweepParameter>{SweepParameter::K, "control.K"},
                    Keyword<SweepParameter>{SweepParameter::K_rel, "control.K_rel"},
                    Keyword<SweepParameter>{SweepParameter::kd, "control.kd"},
                    Keyword<SweepParameter>{SweepParameter::inertia_scale, "plant.inertia_scale"},
                    Keyword<SweepParameter>{SweepParameter::omega0, "orbit.omega0"},
                    Keyword<SweepParameter>{SweepParameter::eccentricity, "orbit.eccentricity"},
                    Keyword<SweepParameter>{SweepParameter::kp, "control.kp"}};
}

// The study keys whose values a sample draws from a distribution, in the order draw_sample
// draws them (each vector one with its components 0, 1, 2 = x, y, z), except the products of
// inertia, which are drawn with the moments but come last so that the others keep their
// numbers: what the standard-normal image maps (study/normal_image.hpp) and what [correlation]
// names, e.g. "plant.inertia.x", "control.K".
enum class DrawnKey : std::uint8_t {
  inertia,
  inertia_misalignment_deg,
  wheel_inertia,
  wheel_momentum0,
  model_inertia,
  K,
  K_rel,
  kd,
  kp,
  omega_rel,
  inertia_products,  // last, so that the earlier keys keep their numbers
};
template <>
constexpr auto keywords<DrawnKey>() {
  return std::array{
      Keyword<DrawnKey>{DrawnKey::inertia, "plant.inertia"},
      Keyword<DrawnKey>{DrawnKey::inertia_misalignment_deg, "plant.inertia_misalignment_deg"},
      Keyword<DrawnKey>{DrawnKey::wheel_inertia, "plant.wheel_inertia"},
      Keyword<DrawnKey>{DrawnKey::wheel_momentum0, "plant.wheel_momentum0"},
      Keyword<DrawnKey>{DrawnKey::model_inertia, "control.model_inertia"},
      Keyword<DrawnKey>{DrawnKey::K, "control.K"},
      Keyword<DrawnKey>{DrawnKey::K_rel, "control.K_rel"},
      Keyword<DrawnKey>{DrawnKey::kd, "control.kd"},
      Keyword<DrawnKey>{DrawnKey::kp, "control.kp"},
      Keyword<DrawnKey>{DrawnKey::omega_rel, "initial.omega_rel"},
      Keyword<DrawnKey>{DrawnKey::inertia_products, "plant.inertia_products"}};
}

// Per-sample quantities a basin map can be binned over. `omega_rel0_norm` is |ω1(0)|, the
// initial relative rate (not the orbital rate ω0); its only word is the older "omega0_norm",
// kept so that existing configs and files keep working.
enum class MapVariable : std::uint8_t { err_n0, err_m0, omega_rel0_norm, K_rel, angle0 };
template <>
constexpr auto keywords<MapVariable>() {
  return std::array{Keyword<MapVariable>{MapVariable::err_n0, "err_n0"},
                    Keyword<MapVariable>{MapVariable::err_m0, "err_m0"},
                    Keyword<MapVariable>{MapVariable::omega_rel0_norm, "omega0_norm"},
                    Keyword<MapVariable>{MapVariable::K_rel, "K_rel"},
                    Keyword<MapVariable>{MapVariable::angle0, "angle0"}};
}

// Target samplers (`control.target`): the fixed control.n, control.m (the default, which has no
// word of its own), or a target drawn per sample (sampling/target.hpp).
enum class TargetKind : std::uint8_t { fixed, random, principal };
template <>
constexpr auto keywords<TargetKind>() {
  return std::array{Keyword<TargetKind>{TargetKind::random, "random"},
                    Keyword<TargetKind>{TargetKind::principal, "principal"}};
}

// The claims `basin falsify` searches counterexamples to (`falsify.claim`; study/falsify.hpp).
enum class FalsifyClaim : std::uint8_t { unique_minimum, p_converged };
template <>
constexpr auto keywords<FalsifyClaim>() {
  return std::array{Keyword<FalsifyClaim>{FalsifyClaim::unique_minimum, "unique_minimum"},
                    Keyword<FalsifyClaim>{FalsifyClaim::p_converged, "p_converged"}};
}

// How `basin falsify` refines its worst designs (`falsify.refine_method`; study/falsify.hpp):
// the built-in Nelder–Mead, or one of NLopt's derivative-free optimisers.
enum class RefineMethod : std::uint8_t { nelder_mead, bobyqa, sbplx, crs2 };
template <>
constexpr auto keywords<RefineMethod>() {
  return std::array{Keyword<RefineMethod>{RefineMethod::nelder_mead, "nelder_mead"},
                    Keyword<RefineMethod>{RefineMethod::bobyqa, "bobyqa"},
                    Keyword<RefineMethod>{RefineMethod::sbplx, "sbplx"},
                    Keyword<RefineMethod>{RefineMethod::crs2, "crs2"}};
}

}  // namespace basin
