#include "perturb/registry.hpp"

#include <fmt/format.h>

#include <cassert>
#include <stdexcept>

#include "model/record.hpp"
#include "perturb/actuator.hpp"
#include "perturb/disturbance.hpp"
#include "perturb/sampled_control.hpp"
#include "perturb/sensor.hpp"
#include "sampling/distributions.hpp"

namespace basin {

const std::vector<const PerturbationKind*>& perturbation_kinds() {
  static const DisturbanceKind disturbance;
  static const ActuatorKind actuator;
  static const SampledControlKind sampled_control;
  static const SensorKind sensor;
  static const std::vector<const PerturbationKind*> kinds = {&disturbance, &actuator,
                                                             &sampled_control, &sensor};
  return kinds;
}

const PerturbationKind::Declarations& PerturbationKind::declarations() const {
  std::call_once(declared_, [this] {
    declarations_.params = params();
    for (const ParamDecl& p : declarations_.params) declarations_.keys.push_back(key(p.key));
    declarations_.recorded = recorded();
    for (const RecordedField& f : declarations_.recorded) declarations_.recorded_width += f.width;
  });
  return declarations_;
}

KindInputs PerturbationKind::inputs(const StudyConfig& cfg, const ParamOverride* override) const {
  KindInputs in;
  const Declarations& d = declarations();
  in.params_.reserve(d.params.size());
  for (std::size_t i = 0; i < d.params.size(); ++i) {
    in.params_.emplace_back(d.params[i].key, cfg.find_param(d.keys[i]));
    if (override != nullptr && override->key == d.keys[i]) {
      in.override_ = override;
      in.override_param_ = d.params[i].key;
    }
  }
  in.omega0 = cfg.omega0;
  in.eccentric = cfg.eccentricity > 0.0;
  in.seed = cfg.seed;
  return in;
}

namespace {

// The value an override puts in place of the draw `drawn`.
double replace(const ParamOverride& o, double drawn) {
  if (o.drawn != nullptr) *o.drawn = drawn;
  return o.value;
}

}  // namespace

double PerturbationKind::scalar(const KindInputs& in, const char* param, Rng* rng,
                                double fallback) {
  const PerturbationParam* p = in.param(param);
  if (p == nullptr) return fallback;
  const double v = rng != nullptr ? draw(p->value.comp[0], *rng) : p->value.comp[0].nominal();
  return in.overridden(param) ? replace(*in.override_, v) : v;
}

Vec3 PerturbationKind::vector(const KindInputs& in, const char* param, Rng* rng,
                              const Vec3& fallback) {
  const PerturbationParam* p = in.param(param);
  if (p == nullptr) return fallback;
  Vec3 v = rng != nullptr ? draw(p->value, *rng) : p->value.nominal();
  if (in.overridden(param)) {
    const auto c = static_cast<Eigen::Index>(in.override_->component);
    v[c] = replace(*in.override_, v[c]);
  }
  return v;
}

const PerturbationKind* find_perturbation_kind(const std::string& section) {
  for (const PerturbationKind* k : perturbation_kinds())
    if (section == k->section()) return k;
  return nullptr;
}

std::vector<RecordedSlot> recorded_slots(const StudyConfig& cfg) {
  std::vector<RecordedSlot> out;
  std::size_t offset = 0;
  for (const PerturbationKind* k : perturbation_kinds()) {
    if (!k->active(cfg)) continue;
    for (const RecordedField& f : k->recorded()) {
      out.push_back({f, offset, k->section()});
      offset += f.width;
    }
  }
  if (offset > kPerturbationSlots) {
    throw std::logic_error(
        "the active perturbations record more values than "
        "RunRecord::perturbation holds; raise kPerturbationSlots");
  }
  return out;
}

void RecordSlots::write(std::string_view field, const double* v, std::size_t width) {
  std::size_t offset = 0;
  for (std::size_t i = 0; i < fields_.size(); ++i) {
    const RecordedField& f = fields_[i];
    if (field == f.name) {
      if (width != f.width)
        throw std::logic_error(
            fmt::format("perturbation {}: field {} declares width {} but is "
                        "written with {} values",
                        kind_, field, f.width, width));
      if (written_[i])
        throw std::logic_error(
            fmt::format("perturbation {}: field {} written twice", kind_, field));
      written_[i] = true;
      if (slots_ != nullptr)
        for (std::size_t k = 0; k < width; ++k) slots_[offset + k] = v[k];
      return;
    }
    offset += f.width;
  }
  throw std::logic_error(fmt::format(
      "perturbation {}: writes field {}, which its recorded() does not declare; add it there "
      "(docs/ARCHITECTURE.md, Add a perturbation)",
      kind_, field));
}

void RecordSlots::check_complete() const {
  for (std::size_t i = 0; i < fields_.size(); ++i)
    if (!written_[i])
      throw std::logic_error(fmt::format(
          "perturbation {}: declares field {} in recorded() but its make() never writes it "
          "(it would be stored as zeros)",
          kind_, fields_[i].name));
}

PerturbationSet make_perturbations(const StudyConfig& cfg, std::uint64_t index,
                                   double* record_slots, const ParamOverride* override) {
  assert(record_slots != nullptr);
  PerturbationSet set;
  // A study that sets no perturbation parameter has no active kind: the ideal loop's runs skip
  // building every kind's inputs (about 1 % of a whole `basin run` of the ideal loop).
  if (cfg.perturbation_params.empty()) return set;
  std::size_t offset = 0;
  for (const PerturbationKind* k : perturbation_kinds()) {
    const KindInputs in = k->inputs(cfg, override);
    if (!in.any()) continue;
    Rng rng(in.seed, index, static_cast<std::uint64_t>(k->stream()));
    RecordSlots slots(k->section(), k->declarations().recorded, record_slots + offset);
    set.items.push_back(k->make(in, index, &rng, &slots));
    slots.check_complete();
    offset += k->recorded_width();
  }
  return set;
}

PerturbationSet nominal_perturbations(const StudyConfig& cfg) {
  PerturbationSet set;
  for (const PerturbationKind* k : perturbation_kinds()) {
    const KindInputs in = k->inputs(cfg);
    if (in.any()) set.items.push_back(k->make(in, 0, nullptr, nullptr));
  }
  return set;
}

}  // namespace basin
