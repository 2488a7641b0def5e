// The /estimate group of `basin estimate -o` (docs/RESULTS.md#estimate).
#include <fmt/format.h>

#include "study/estimate.hpp"

namespace basin {

namespace {

Column f64(const char* name, std::vector<double> v, std::vector<std::size_t> shape,
           const char* desc) {
  return Column{name, std::move(v), {}, std::move(shape), "", desc, false, {}};
}

Column i64(const char* name, std::vector<std::int64_t> v, const char* desc) {
  const std::size_t n = v.size();
  return Column{name, {}, std::move(v), {n}, "", desc, true, {}};
}

Table method_table(const RareEstimate& e, std::uint64_t runs) {
  Table t;
  t.group = "/estimate/" + e.method;
  const std::size_t k = e.thresholds.size();
  t.columns.push_back(f64("threshold", e.thresholds, {k}, "level threshold b_i of the score"));
  t.columns.push_back(
      f64("conditional", e.conditional, {k}, "conditional probability of the level"));
  t.columns.push_back(f64("level_cov", e.level_cov, {k}, "its c.o.v. (NaN: not estimated)"));
  t.attrs = {{"p", e.p},
             {"cov", e.cov},
             {"ci_low", e.ci_low},
             {"ci_high", e.ci_high},
             {"confidence", e.confidence},
             {"runs", static_cast<std::int64_t>(runs)},
             {"points", static_cast<std::int64_t>(e.evaluations)},
             {"levels", static_cast<std::int64_t>(k)},
             {"reached", std::int64_t{e.reached ? 1 : 0}},
             {"cov_levels", e.cov_levels},
             {"lineages", e.lineages}};
  return t;
}

Table failures_table(const EstimateReport& rep) {
  Table t;
  t.group = "/estimate/failures";
  const std::size_t k = rep.failures.size();
  const auto d = static_cast<std::size_t>(rep.image.dimension());
  std::vector<std::int64_t> method, outcome;
  std::vector<double> u, score, metric;
  for (const FailurePoint& p : rep.failures) {
    method.push_back(p.method == "subset_simulation" ? 0 : 1);
    for (Eigen::Index c = 0; c < p.u.size(); ++c) u.push_back(p.u[c]);
    score.push_back(p.score);
    metric.push_back(p.metric);
    outcome.push_back(static_cast<std::int64_t>(p.outcome));
  }
  t.columns.push_back(i64("method", method, "0: subset_simulation, 1: cross_entropy_is"));
  t.columns.push_back(f64("u", u, {k, d}, "the point in the standard-normal image"));
  t.columns.push_back(f64("score", score, {k}, "the failure score g (>= 0)"));
  t.columns.push_back(
      f64("metric", metric, {k}, "the condition's metric, study units (NaN: outcome)"));
  t.columns.push_back(i64("outcome", outcome, "outcome code of the run"));
  return t;
}

}  // namespace

std::vector<Table> estimate_tables(const EstimateReport& rep, const EstimateOptions& opt) {
  Table top;
  top.group = "/estimate";
  top.attrs = {{"failure", rep.failure.text},
               {"seed", static_cast<std::int64_t>(opt.seed)},
               {"index", static_cast<std::int64_t>(opt.index)},
               {"samples_per_level", static_cast<std::int64_t>(opt.samples_per_level)},
               {"p0", opt.p0},
               {"dimension", std::int64_t{rep.image.dimension()}},
               {"coordinates", fmt::format("{}", fmt::join(rep.image.names, ","))},
               {"physical", rep.physical},
               {"physical_cov", rep.physical_cov}};
  std::vector<Table> tables{top};
  for (std::size_t i = 0; i < rep.estimates.size(); ++i)
    tables.push_back(method_table(rep.estimates[i], rep.runs[i]));
  tables.push_back(failures_table(rep));
  return tables;
}

}  // namespace basin
