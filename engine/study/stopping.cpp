#include "study/stopping.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include "io/results_file.hpp"
#include "model/metrics.hpp"
#include "stats/sequential.hpp"

namespace basin {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return s;
}

// The value of a metric in a record, in SI (model/metrics.hpp: one column, or the largest
// of the three).
double metric_value(const SampleField& f, int component, const RunRecord& rec) {
  double v[3];
  std::memcpy(v, reinterpret_cast<const char*>(&rec) + f.offset, f.width * sizeof(double));
  if (component < 0) return v[0];
  if (component == kMaxOverAxes) return std::max({v[0], v[1], v[2]});
  return v[component];
}

int field_index(const char* name) {
  const std::vector<SampleField>& fields = sample_fields();
  for (std::size_t i = 0; i < fields.size(); ++i)
    if (std::strcmp(fields[i].name, name) == 0) return static_cast<int>(i);
  throw std::logic_error(std::string("no /samples field ") + name);
}

}  // namespace

std::optional<StoppingRule> parse_stopping_rule(std::string_view text, std::string& error) {
  const std::string_view t = trim(text);
  StoppingRule r;
  r.text = std::string(t);
  if (t == "decided") {
    r.kind = StoppingRule::Kind::decided;
    return r;
  }
  constexpr std::string_view head = "p_converged.halfwidth";
  const auto usage = [&](const std::string& what) {
    error = fmt::format(
        "--until \"{}\": {}; write \"p_converged.halfwidth <= X\" (X in (0, 0.5), e.g. 0.005) "
        "or \"decided\" (every requirement of the study passes or fails)",
        text, what);
    return std::nullopt;
  };
  if (!t.starts_with(head)) return usage("unknown rule");
  std::string_view rest = trim(t.substr(head.size()));
  if (!rest.starts_with("<=")) return usage("expected <= after p_converged.halfwidth");
  rest = trim(rest.substr(2));
  double x = 0.0;
  const auto [end, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), x);
  if (ec != std::errc() || end != rest.data() + rest.size())
    return usage(fmt::format("\"{}\" is not a number", rest));
  if (!(x > 0.0 && x < 0.5)) return usage(fmt::format("the half-width {} is not in (0, 0.5)", x));
  r.halfwidth = x;
  return r;
}

StoppingMonitor::StoppingMonitor(StoppingRule rule, const MonitoredStudy& study)
    : rule_(std::move(rule)), alpha_(1.0 - study.requirements.confidence) {
  const std::string& path = study.path;
  if (study.sweep)
    throw ConfigError(fmt::format(
        "{}: --until does not apply to a study with a [sweep] (each sweep value is a study of "
        "its own: run them one by one)",
        path));
  if (rule_.kind == StoppingRule::Kind::halfwidth) return;
  const RequirementsSpec& req = study.requirements;
  if (!req.any())
    throw ConfigError(fmt::format(
        "{}: --until decided needs [requirements] (p_converged_min, t_settle_max or metrics) "
        "to decide; or stop on \"p_converged.halfwidth <= X\"",
        path));
  if (req.p_converged_min) {
    reqs_.push_back(
        {fmt::format("p_converged_min = {:g}", *req.p_converged_min), *req.p_converged_min});
    indicators_.emplace_back();
  }
  if (req.t_settle_max) {
    const double q = req.t_settle_quantile.value_or(0.95);
    reqs_.push_back({fmt::format("t_settle p{:g} <= {:g} s", 100.0 * q, *req.t_settle_max), q});
    indicators_.push_back(Indicator{field_index("t_settle"), -1, *req.t_settle_max});
  }
  for (const MetricBound& b : req.metrics) {
    if (b.q >= 1.0)
      throw ConfigError(fmt::format(
          "{}: --until decided cannot decide \"{}\": a sample maximum can fail a finite study "
          "but never pass it; bound a quantile instead (e.g. {}.p99.9)",
          path, b.text, b.metric));
    const MetricDecl* d = find_metric(b.metric);
    if (d == nullptr || (d->gyrostat && !study.gyrostat))
      throw ConfigError(fmt::format("{}: --until decided: the study stores no metric {} (\"{}\")",
                                    path, b.metric, b.text));
    const double factor = *unit_factor(d->dim, b.unit, study.orbit_period);
    reqs_.push_back({b.text, b.q});
    indicators_.push_back(Indicator{field_index(d->field), d->component, b.value * factor});
  }
}

void StoppingMonitor::add(const RunRecord& rec) {
  ++n_;
  const bool converged = rec.out.outcome == Outcome::converged;
  converged_ += converged;
  const std::vector<SampleField>& fields = sample_fields();
  for (std::size_t i = 0; i < reqs_.size(); ++i) {
    bool ok = converged;
    if (const auto& ind = indicators_[i]) {
      // An undefined value (t_settle of a run that never settled) is the worst case, as in
      // `basin check`.
      const double v =
          metric_value(fields[static_cast<std::size_t>(ind->field)], ind->component, rec);
      ok = !std::isnan(v) && v <= ind->limit;
    }
    reqs_[i].successes += ok;
  }
}

stats::Interval StoppingMonitor::p_converged() const {
  return stats::bernoulli_confidence_sequence(converged_, n_, alpha_);
}

bool StoppingMonitor::met() {
  if (n_ == 0) return false;
  if (rule_.kind == StoppingRule::Kind::halfwidth) {
    const stats::Interval c = p_converged();
    return 0.5 * (c.high - c.low) <= rule_.halfwidth;
  }
  bool all = true;
  for (MonitoredRequirement& r : reqs_) {
    r.verdict = stats::sequential_verdict(r.successes, n_, r.q, alpha_);
    all = all && r.verdict != stats::SequentialVerdict::undecided;
  }
  return all;
}

std::string StoppingMonitor::state_text() const {
  const stats::Interval c = p_converged();
  const double p = n_ ? double(converged_) / double(n_) : std::numeric_limits<double>::quiet_NaN();
  std::string out = fmt::format("P(converged) {:.4f} [{:.4f}, {:.4f}] (anytime-valid {:g} %)", p,
                                c.low, c.high, 100.0 * (1.0 - alpha_));
  if (rule_.kind == StoppingRule::Kind::halfwidth)
    return out + fmt::format("; half-width {:.4g} (rule: <= {:g})", 0.5 * (c.high - c.low),
                             rule_.halfwidth);
  for (const MonitoredRequirement& r : reqs_)
    out += fmt::format("; {}: {}", r.text, stats::verdict_name(r.verdict));
  return out;
}

}  // namespace basin
