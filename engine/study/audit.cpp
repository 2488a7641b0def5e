#include "study/audit.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <iterator>
#include <memory>
#include <stdexcept>

#include "dynamics/laws.hpp"
#include "io/results_file.hpp"
#include "model/so3.hpp"
#include "perturb/registry.hpp"
#include "sampling/rng.hpp"
#include "study/normal_image.hpp"
#include "study/sample.hpp"

namespace basin {

namespace {

using DrawnTable = std::array<std::array<double, 3>, kDrawnKeys>;

std::string number(double v) {
  return fmt::format("{:.6g}", v);
}

std::string component_key(const std::string& key, int c, bool vector) {
  return vector ? fmt::format("{}.{}", key, "xyz"[c]) : key;
}

std::size_t slot(DrawnKey key) {
  return static_cast<std::size_t>(key);
}

// The column of a case table that fixes component c of a drawn key, if any.
std::optional<std::size_t> case_column(const StudyConfig& cfg, DrawnKey key, int c) {
  if (!cfg.cases) return std::nullopt;
  return cfg.cases->column(drawn_component_name({key, c}));
}

// Row 0's quaternion of a case table that fixes the attitude, if any.
std::optional<Mat3> case_attitude(const StudyConfig& cfg, std::size_t row) {
  if (!cfg.cases || !cfg.cases->column(kCaseAttitudeColumns[0])) return std::nullopt;
  Eigen::Vector4d q;
  for (int i = 0; i < 4; ++i)
    q[i] =
        cfg.cases->at(row, *cfg.cases->column(kCaseAttitudeColumns[static_cast<std::size_t>(i)]));
  return rotation_from_quaternion(q);
}

// Sample 0's draws, remembered: its drawn keys and attitude, with a case table's row 0 in
// place of the draws it fixes (as draw_sample's case source takes them: the draw is made, the
// cell is used).
class RecordingSource final : public InputSource {
 public:
  explicit RecordingSource(const StudyConfig& cfg) : cfg_(cfg) {}
  double value(const Distribution& d, Rng& rng, DrawnKey key, int c) const override {
    double v = InputSource::value(d, rng, key, c);
    if (const auto col = case_column(cfg_, key, c)) v = cfg_.cases->at(0, *col);
    values[slot(key)][static_cast<std::size_t>(c)] = v;
    return v;
  }
  Mat3 attitude(const AttitudeSpec& a, Rng& rng) const override {
    R = InputSource::attitude(a, rng);
    if (const auto fixed = case_attitude(cfg_, 0)) R = *fixed;
    return R;
  }
  mutable DrawnTable values{};
  mutable Mat3 R = Mat3::Identity();

 private:
  const StudyConfig& cfg_;
};

// What sample 0 drew, remembered once for every move of the audit.
struct Sample0 {
  StudyConfig cfg;
  DrawnTable values{};
  Mat3 R = Mat3::Identity();
};

// Sample 0's draws again, with at most one drawn value or the attitude replaced. Each draw is
// still made from its stream, so that a stream a key shares (the misalignment's angle and axis)
// moves on exactly as it did; a redrawn inertia takes sample 0's accepted moments at once.
class ReplaySource final : public InputSource {
 public:
  explicit ReplaySource(const Sample0& s) : values_(s.values), R_(s.R) {}
  void replace(DrawnKey key, int c, double v) {
    values_[slot(key)][static_cast<std::size_t>(c)] = v;
  }
  void replace_attitude(const Mat3& R) { R_ = R; }
  Vec3 vector(DrawnKey key) const {
    const auto& v = values_[slot(key)];
    return {v[0], v[1], v[2]};
  }
  double value(const Distribution& d, Rng& rng, DrawnKey key, int c) const override {
    (void)InputSource::value(d, rng, key, c);
    return values_[slot(key)][static_cast<std::size_t>(c)];
  }
  Mat3 attitude(const AttitudeSpec& a, Rng& rng) const override {
    (void)InputSource::attitude(a, rng);
    return R_;
  }

 private:
  DrawnTable values_;
  Mat3 R_;
};

struct ValueMove {
  std::string how;
  double value;
};

double standard_normal_cdf(double u) {
  return 0.5 * std::erfc(-u / std::sqrt(2.0));
}

// The choice values other than v: the next one in the list after v, then the farthest from v.
std::vector<ValueMove> choice_moves(const Distribution& d, double v) {
  std::vector<ValueMove> out;
  const auto& vals = d.values;
  const auto at = std::find(vals.begin(), vals.end(), v);
  const std::size_t i = at == vals.end() ? 0 : static_cast<std::size_t>(at - vals.begin());
  out.push_back({"the next choice value", vals[(i + 1) % vals.size()]});
  const auto far = std::max_element(vals.begin(), vals.end(), [v](double a, double b) {
    return std::abs(a - v) < std::abs(b - v);
  });
  out.push_back({"the farthest choice value", *far});
  return out;
}

// The ways to move a value v drawn from d, in the order tried: to the quantile Φ(±1) on the
// other side of the nominal, to the quantile Φ(±3.5) there (near the end of its support; a
// choice: another value, then the farthest), by ±1 %, and to v/1000, beyond the distribution
// (a limit that the runs never reach at the drawn values binds there). Moves that leave v's
// bits unchanged, and repeats, are left out.
std::vector<ValueMove> value_moves(const Distribution& d, double v) {
  std::vector<ValueMove> moves;
  if (d.kind == Distribution::Kind::choice) {
    moves = choice_moves(d, v);
  } else {
    const double side = v < d.nominal() ? 1.0 : -1.0;
    for (const double u : {side, 3.5 * side})
      moves.push_back(
          {fmt::format("quantile {:.4g}", standard_normal_cdf(u)), from_standard_normal(d, u)});
  }
  // Small moves, for a value whose quantile moves leave the physical set (a principal moment
  // against the triangle inequality).
  moves.push_back({"v·1.01", v * 1.01});
  moves.push_back({"v·0.99", v * 0.99});
  moves.push_back({"v/1000 (beyond its distribution)", v / 1000.0});
  std::vector<ValueMove> out;
  for (const ValueMove& m : moves) {
    const auto same = [&m](double x) { return std::memcmp(&x, &m.value, sizeof x) == 0; };
    if (same(v) ||
        std::any_of(out.begin(), out.end(), [&](const ValueMove& o) { return same(o.value); }))
      continue;
    out.push_back(m);
  }
  return out;
}

// Whether the inertias of `src` are physical after a move of `key` (the sampler would redraw
// them forever otherwise): the plant's tensor, moments and products, or a given model's moments.
bool physical_after_move(const StudyConfig& cfg, const ReplaySource& src, DrawnKey key) {
  if (key == DrawnKey::model_inertia)
    return physical_principal_moments(src.vector(DrawnKey::model_inertia));
  if (key != DrawnKey::inertia && key != DrawnKey::inertia_products) return true;
  std::optional<Vec3> products;
  if (cfg.inertia_products) products = src.vector(DrawnKey::inertia_products);
  return physical_plant_inertia(src.vector(DrawnKey::inertia), products);
}

AuditKey drawn_key(const std::shared_ptr<const Sample0>& s, const DrawnValue& dv) {
  const double v = s->values[slot(dv.key)][static_cast<std::size_t>(dv.component)];
  AuditKey k{drawn_component_name({dv.key, dv.component}), number(v), {}};
  for (const ValueMove& m : value_moves(*dv.dist, v)) {
    k.moves.push_back({fmt::format("{} → {}", m.how, number(m.value)),
                       [s, dv, x = m.value]() -> std::optional<RunInput> {
                         ReplaySource src(*s);
                         src.replace(dv.key, dv.component, x);
                         if (!physical_after_move(s->cfg, src, dv.key)) return std::nullopt;
                         return draw_sample(s->cfg, 0, src);
                       }});
  }
  return k;
}

AuditKey attitude_key(const std::shared_ptr<const Sample0>& s) {
  AuditKey k{"initial.attitude",
             fmt::format("a rotation of {:.4g} deg", rotation_angle(s->R) * 180.0 / kPi),
             {}};
  for (const std::uint64_t other : {1, 2}) {
    k.moves.push_back({fmt::format("sample {}'s draw", other), [s, other]() {
                         Rng r = make_rng(s->cfg.seed, other, Stream::attitude);
                         ReplaySource src(*s);
                         src.replace_attitude(InputSource{}.attitude(s->cfg.attitude, r));
                         return std::optional<RunInput>(draw_sample(s->cfg, 0, src));
                       }});
  }
  return k;
}

// The value sample 0 draws for component c of the perturbation parameter `key`.
double drawn_perturbation(const StudyConfig& cfg, const std::string& key, int c) {
  double v = kNaN;
  const ParamOverride o{key, static_cast<std::size_t>(c), 0.0, &v};
  RunRecord scratch;
  (void)make_perturbations(cfg, 0, scratch.perturbation, &o);
  return v;
}

AuditKey perturbation_key(const std::shared_ptr<const Sample0>& s, const PerturbationParam& p,
                          int c) {
  const double v = drawn_perturbation(s->cfg, p.key, c);
  AuditKey k{component_key(p.key, c, p.is_vector), number(v), {}};
  for (const ValueMove& m : value_moves(p.value.comp[static_cast<std::size_t>(c)], v)) {
    k.moves.push_back(
        {fmt::format("{} → {}", m.how, number(m.value)), [s, key = p.key, c, x = m.value]() {
           RunInput in = draw_sample(s->cfg, 0);
           const ParamOverride o{key, static_cast<std::size_t>(c), x, nullptr};
           RunRecord scratch;
           in.perturbations = make_perturbations(s->cfg, 0, scratch.perturbation, &o);
           return std::optional<RunInput>(std::move(in));
         }});
  }
  return k;
}

// The rows of a case table whose cells in `cols` differ from row 0's and from those of every
// row taken before (up to five, in order): the moves of a key the table fixes.
std::vector<std::size_t> other_rows(const CaseTable& t, const std::vector<std::size_t>& cols) {
  const auto same = [&](std::size_t r1, std::size_t r2) {
    return std::all_of(cols.begin(), cols.end(), [&](std::size_t c) {
      const double a = t.at(r1, c), b = t.at(r2, c);
      return std::memcmp(&a, &b, sizeof a) == 0;
    });
  };
  std::vector<std::size_t> rows;
  for (std::size_t r = 1; r < t.rows && rows.size() < 5; ++r) {
    if (same(0, r) ||
        std::any_of(rows.begin(), rows.end(), [&](std::size_t o) { return same(o, r); }))
      continue;
    rows.push_back(r);
  }
  return rows;
}

// Sample 0 of a case study with row 0's cells in `cols` replaced by row `other`'s: the same
// study with that one key moved, run through the table as `basin run` runs it.
RunInput case_row_moved(const StudyConfig& cfg, const std::vector<std::size_t>& cols,
                        std::size_t other) {
  auto t = std::make_shared<CaseTable>(*cfg.cases);
  for (const std::size_t c : cols) t->cells[c] = t->at(other, c);
  StudyConfig moved = cfg;
  moved.cases = t;
  return draw_sample(moved, 0);
}

// The keys a case table fixes (docs/MODEL.md#case-tables): each column, and the attitude's four
// together; moved to the cells of other rows.
std::vector<AuditKey> case_keys(const std::shared_ptr<const Sample0>& s) {
  const CaseTable& t = *s->cfg.cases;
  std::vector<AuditKey> keys;
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    const std::string& name = t.columns[c];
    if (name == kCaseAttitudeColumns[0]) {
      std::vector<std::size_t> q;
      for (const char* col : kCaseAttitudeColumns) q.push_back(*t.column(col));
      AuditKey k{"initial.attitude", "row 0's quaternion", {}};
      for (const std::size_t r : other_rows(t, q))
        k.moves.push_back({fmt::format("row {}'s quaternion", r), [s, q, r]() {
                             return std::optional<RunInput>(case_row_moved(s->cfg, q, r));
                           }});
      keys.push_back(std::move(k));
      continue;
    }
    if (std::find(kCaseAttitudeColumns.begin(), kCaseAttitudeColumns.end(), name) !=
        kCaseAttitudeColumns.end())
      continue;
    const std::optional<DrawnComponent> d = parse_drawn_component(name);
    AuditKey k{name, "row 0: " + number(t.at(0, c)), {}};
    for (const std::size_t r : other_rows(t, {c})) {
      k.moves.push_back({fmt::format("row {}'s cell {}", r, number(t.at(r, c))),
                         [s, d, c, r]() -> std::optional<RunInput> {
                           if (d) {  // an inertia moved alone must stay physical
                             ReplaySource src(*s);
                             src.replace(d->key, d->component, s->cfg.cases->at(r, c));
                             if (!physical_after_move(s->cfg, src, d->key)) return std::nullopt;
                           }
                           return case_row_moved(s->cfg, {c}, r);
                         }});
    }
    keys.push_back(std::move(k));
  }
  return keys;
}

// Whether the case table of `cfg` fixes component c of a perturbation parameter.
bool case_fixes(const StudyConfig& cfg, const PerturbationParam& p, int c) {
  return cfg.cases && cfg.cases->column(component_key(p.key, c, p.is_vector));
}

std::shared_ptr<const Sample0> record_sample0(const StudyConfig& cfg) {
  auto s = std::make_shared<Sample0>();
  s->cfg = case_row_config(cfg, 0);
  const RecordingSource rec(s->cfg);
  (void)draw_sample(s->cfg, 0, rec);
  s->values = rec.values;
  s->R = rec.R;
  return s;
}

}  // namespace

StudyConfig audit_config(const StudyConfig& row, double horizon) {
  StudyConfig c = row;
  c.integrator.t_final = std::min(c.integrator.t_final, horizon);
  c.integrator.max_wall_seconds = kInf;
  return c;
}

std::vector<AuditKey> audit_keys(const StudyConfig& cfg) {
  const std::shared_ptr<const Sample0> s = record_sample0(cfg);
  std::vector<AuditKey> keys;
  for (const DrawnValue& dv : drawn_values(cfg)) {
    if (!dv.dist->is_literal() && !case_column(cfg, dv.key, dv.component))
      keys.push_back(drawn_key(s, dv));
  }
  if (!(cfg.attitude.kind == AttitudeSpec::Kind::ball && !(cfg.attitude.max_angle > 0.0)) &&
      !case_attitude(cfg, 0))
    keys.push_back(attitude_key(s));
  for (const PerturbationParam& p : cfg.perturbation_params)
    for (int c = 0; c < (p.is_vector ? 3 : 1); ++c)
      if (!p.value.comp[static_cast<std::size_t>(c)].is_literal() && !case_fixes(cfg, p, c))
        keys.push_back(perturbation_key(s, p, c));
  if (cfg.cases) {
    std::vector<AuditKey> fixed = case_keys(s);
    keys.insert(keys.end(), std::make_move_iterator(fixed.begin()),
                std::make_move_iterator(fixed.end()));
  }
  return keys;
}

bool same_outputs(const RunOutputs& a, const RunOutputs& b, bool with_lyapunov) {
  RunRecord ra, rb;
  ra.out = a;
  rb.out = b;
  const std::size_t begin = offsetof(RunRecord, out), end = begin + sizeof(RunOutputs);
  const auto* pa = reinterpret_cast<const unsigned char*>(&ra);
  const auto* pb = reinterpret_cast<const unsigned char*>(&rb);
  for (const SampleField& f : sample_fields()) {
    if (f.offset < begin || f.offset >= end) continue;
    if (!with_lyapunov &&
        (f.offset == offsetof(RunRecord, out.V0) || f.offset == offsetof(RunRecord, out.V_final)))
      continue;
    const std::size_t bytes = f.width * (f.mem == SampleField::MemType::i32 ? 4 : 8);
    if (std::memcmp(pa + f.offset, pb + f.offset, bytes) != 0) return false;
  }
  return true;
}

AuditReport run_audit(const StudyConfig& cfg, const std::vector<AuditKey>& keys) {
  AuditReport report;
  report.horizon = cfg.integrator.t_final;
  const bool lyapunov = law_traits(cfg.law).has_lyapunov;
  const RunOutputs base = integrate_run(draw_sample(cfg, 0));
  const std::shared_ptr<const Sample0> s = record_sample0(cfg);
  if (!same_outputs(base, integrate_run(draw_sample(s->cfg, 0, ReplaySource(*s))), lyapunov))
    throw std::logic_error(
        "the dispersion audit's replay of sample 0 does not reproduce its run: its pairs of "
        "runs would not differ in one key alone");
  for (const AuditKey& k : keys) {
    AuditKeyResult r{k.key, k.value, 0, {}};
    for (const AuditMove& m : k.moves) {
      const std::optional<RunInput> in = m.input();
      if (!in) continue;
      ++r.moves_tried;
      if (!same_outputs(base, integrate_run(*in), lyapunov)) {
        r.changed_by = m.how;
        break;
      }
    }
    report.keys.push_back(std::move(r));
  }
  return report;
}

std::vector<std::string> AuditReport::dead() const {
  std::vector<std::string> out;
  for (const AuditKeyResult& k : keys)
    if (k.dead()) out.push_back(k.key);
  return out;
}

std::vector<std::string> AuditReport::unmoved() const {
  std::vector<std::string> out;
  for (const AuditKeyResult& k : keys)
    if (k.unmoved()) out.push_back(k.key);
  return out;
}

std::string describe_audit(const AuditReport& report) {
  std::size_t width = 3, vwidth = 8;
  for (const AuditKeyResult& k : report.keys) {
    width = std::max(width, k.key.size());
    vwidth = std::max(vwidth, k.value.size());
  }
  std::string s = fmt::format(
      "dispersion audit: sample 0 against the same sample with one key moved, horizon {:g} s\n"
      "{:<{}}  {:<{}}  {:>5}  {}\n",
      report.horizon, "key", width, "sample 0", vwidth, "moves", "result");
  for (const AuditKeyResult& k : report.keys)
    s += fmt::format("{:<{}}  {:<{}}  {:>5}  {}\n", k.key, width, k.value, vwidth, k.moves_tried,
                     k.unmoved() ? std::string("NOT CHECKED: no move was possible")
                     : k.dead()  ? std::string("DEAD: no move changed the run's outputs")
                                 : "reaches the model (" + k.changed_by + ")");
  const std::vector<std::string> dead = report.dead(), unmoved = report.unmoved();
  if (report.keys.empty())
    s += "audit: the study disperses no key\n";
  else if (dead.empty() && unmoved.empty())
    s += fmt::format("audit: {} dispersed key{} checked, every one reaches the model\n",
                     report.keys.size(), report.keys.size() == 1 ? "" : "s");
  if (!dead.empty())
    s += fmt::format("audit: {} of {} dispersed keys never reach the model: {}\n", dead.size(),
                     report.keys.size(), fmt::join(dead, ", "));
  if (!unmoved.empty())
    s += fmt::format("audit: {} of {} dispersed keys could not be moved: {}\n", unmoved.size(),
                     report.keys.size(), fmt::join(unmoved, ", "));
  return s;
}

}  // namespace basin
