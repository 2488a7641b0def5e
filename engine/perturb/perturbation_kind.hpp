// The declaration side of a perturbation: what a study writes to switch it on (its [section]
// and keys), what it draws per sample (from its own random stream), what it records, and the
// run-time object that acts on the loop (dynamics/perturbation.hpp). One perturbation is one
// PerturbationKind in one file of perturb/, listed once in perturb/registry.cpp.
//
// Everything generic is done from these declarations: the config reader parses the declared
// keys (scalar or 3-vector parameters, literal or distribution), `basin validate` prints them,
// `basin compare` compares them, the results file stores the recorded fields under their
// names in /samples, and replay checks them bit for bit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "dynamics/perturbation.hpp"
#include "model/config.hpp"
#include "sampling/rng.hpp"

namespace basin {

struct ParamDecl {
  const char* key;      // within the section, e.g. "torque_body"
  bool is_vector;       // a 3-vector parameter (else a scalar)
  const char* units;    // e.g. "N*m"
  const char* meaning;  // one line for docs and messages
  // The values it may take (every value a distribution can draw, every swept value): the
  // reader and validate() check them generically.
  double min = -kInf;
  bool min_open = false;  // min itself excluded
  double max = kInf;
};

// One per-sample field a perturbation records: `width` doubles of RunRecord::perturbation.
struct RecordedField {
  const char* name;  // dataset name in /samples
  std::size_t width;
  const char* units;
  const char* description;
};

// Where a kind's make() writes what it records: the kind's own slots of RunRecord::perturbation,
// written by field name with the width its recorded() declares. A field that is not declared,
// one written with another width or twice, and (checked by the registry after make()) a
// declared field left unwritten are programming errors: std::logic_error naming the kind and
// the field, which tests/perturb/test_perturbation_contracts.cpp runs every kind into.
class RecordSlots {
 public:
  RecordSlots(const char* kind, std::vector<RecordedField> fields, double* slots)
      : kind_(kind), fields_(std::move(fields)), slots_(slots), written_(fields_.size(), false) {}

  void set(std::string_view field, double v) { write(field, &v, 1); }
  void set(std::string_view field, const Vec3& v) {
    const double w[3] = {v[0], v[1], v[2]};
    write(field, w, 3);
  }
  // Every declared field was written.
  void check_complete() const;

 private:
  void write(std::string_view field, const double* v, std::size_t width);
  const char* kind_;
  std::vector<RecordedField> fields_;
  double* slots_;
  std::vector<bool> written_;
};

class PerturbationKind;

// One drawn value replaced: component `component` (0 for a scalar) of the parameter `key` (the
// full dotted key, e.g. "actuator.torque_max") takes `value` instead of its draw. The draw is
// still made, so every other value of the sample's streams stays as drawn: what the dispersion
// audit of `basin validate --audit` (study/audit.hpp) moves a perturbation parameter with.
struct ParamOverride {
  std::string key;
  std::size_t component = 0;
  double value = 0.0;
  double* drawn = nullptr;  // when set, receives the value the override replaces
};

// What a kind's make() reads of the study: the values the study gives the kind's own declared
// parameters, the orbit, and the seed (per-step noise draws from Rng(seed, index, stream,
// step)). The registry builds it (PerturbationKind::inputs); a kind never reads the rest of the
// study when it makes a perturbation, so it cannot come to depend on another section's keys.
class KindInputs {
 public:
  // The study's value of the declared parameter `key` (within the section, e.g. "torque_body"),
  // or nullptr when the study does not set it.
  const PerturbationParam* param(std::string_view key) const {
    for (const auto& [k, p] : params_)
      if (key == k) return p;
    return nullptr;
  }
  bool any() const {  // the study sets one of the parameters: the kind is active
    for (const auto& kp : params_)
      if (kp.second != nullptr) return true;
    return false;
  }
  // The parameter `key` (within the section) has an override (ParamOverride).
  bool overridden(std::string_view key) const {
    return override_param_ != nullptr && key == override_param_;
  }
  double omega0 = 0.0;     // rad/s
  bool eccentric = false;  // eccentricity > 0
  std::uint64_t seed = 0;  // the study's

 private:
  friend class PerturbationKind;
  std::vector<std::pair<const char*, const PerturbationParam*>> params_;
  // The override of one of this kind's parameters (override_param_: its key within the
  // section), or none.
  const ParamOverride* override_ = nullptr;
  const char* override_param_ = nullptr;
};

class PerturbationKind {
 public:
  virtual ~PerturbationKind() = default;
  // Its table in a study file, e.g. "disturbance" for [disturbance].
  virtual const char* section() const = 0;
  virtual std::vector<ParamDecl> params() const = 0;
  // Its Philox stream of per-sample draws (sampling/rng.hpp, Stream): an id of its own, never
  // reused, so that adding or removing the perturbation never changes another quantity's
  // draws. Declared in the Stream table, whose ids a static_assert keeps distinct.
  virtual Stream stream() const = 0;
  // Every stream it draws from: stream() and any other (the sensor's per-step noise).
  virtual std::vector<Stream> streams() const { return {stream()}; }
  // What it records per sample, in slot order.
  virtual std::vector<RecordedField> recorded() const = 0;
  // Checks beyond the generic ones (a parameter's allowed range, combinations).
  virtual std::vector<ConfigIssue> validate(const StudyConfig& /*cfg*/) const { return {}; }
  // The run-time perturbation of sample `index` from the study's `in`puts (inputs(cfg)). With
  // `rng` it draws from it (the sample's own stream) and writes every field of recorded() into
  // `slots`; without, it uses nominal values and no random noise (what `basin equilibria`
  // analyses), and `slots` is null.
  virtual std::shared_ptr<const Perturbation> make(const KindInputs& in, std::uint64_t index,
                                                   Rng* rng, RecordSlots* slots) const = 0;
  // A scalar parameter's value for this sample: drawn with `rng`, nominal without; `fallback`
  // when the study does not set it.
  static double scalar(const KindInputs& in, const char* param, Rng* rng, double fallback);
  static Vec3 vector(const KindInputs& in, const char* param, Rng* rng, const Vec3& fallback);

  // What make() may read of `cfg` (KindInputs), with `override` applied when it names one of
  // this kind's parameters.
  KindInputs inputs(const StudyConfig& cfg, const ParamOverride* override = nullptr) const;
  // The dotted key of a declared parameter, e.g. "disturbance.torque_body".
  std::string key(const char* param) const { return std::string(section()) + "." + param; }
  // Active when the study sets any of its parameters.
  bool active(const StudyConfig& cfg) const { return inputs(cfg).any(); }
  std::size_t recorded_width() const { return declarations().recorded_width; }

  // params(), their dotted keys and recorded(), built once per kind (its declarations never
  // change): what inputs() and the registry read for every sample, without building the
  // declarations and their strings anew each time.
  struct Declarations {
    std::vector<ParamDecl> params;
    std::vector<std::string> keys;  // key(params[i].key)
    std::vector<RecordedField> recorded;
    std::size_t recorded_width = 0;
  };
  const Declarations& declarations() const;

 private:
  mutable std::once_flag declared_;
  mutable Declarations declarations_;
};

}  // namespace basin
