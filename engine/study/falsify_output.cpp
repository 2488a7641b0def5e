#include "study/falsify_output.hpp"

#include <fmt/format.h>

#include <vector>

#include "io/config_writer.hpp"

namespace basin {

// /falsify: one row per design in report order, the worst design's fresh estimate as attrs.
Table falsify_table(const FalsifyReport& rep, const StudyConfig& cfg) {
  Table t;
  t.group = "/falsify";
  const std::size_t k = rep.designs.size();
  std::vector<std::int64_t> sample, refined, neq, nmin, nsp, viol, runs, conv, spur, cex;
  std::vector<double> moments, inertia, n, m, K, Krel, kd, sf, lo, hi, pc, plo, phi, sev;
  for (const DesignResult& r : rep.designs) {
    const Design& d = r.design;
    sample.push_back(static_cast<std::int64_t>(r.sample));
    refined.push_back(r.refined ? 1 : 0);
    for (int i = 0; i < 3; ++i) {
      moments.push_back(d.moments[i]);
      n.push_back(d.n[i]);
      m.push_back(d.m[i]);
      for (int j = 0; j < 3; ++j) inertia.push_back(i == j ? d.moments[i] : 0.0);
    }
    K.push_back(d.K);
    Krel.push_back(d.K / d.moments.maxCoeff());
    kd.push_back(d.kd);
    neq.push_back(r.n_equilibria);
    nmin.push_back(r.n_minima);
    nsp.push_back(static_cast<std::int64_t>(r.stable_spurious.size()));
    viol.push_back(r.violates_census ? 1 : 0);
    runs.push_back(static_cast<std::int64_t>(r.runs));
    conv.push_back(static_cast<std::int64_t>(r.converged));
    spur.push_back(static_cast<std::int64_t>(r.spurious));
    sf.push_back(r.spurious_fraction);
    lo.push_back(r.ci_low);
    hi.push_back(r.ci_high);
    pc.push_back(r.p_converged);
    plo.push_back(r.p_low);
    phi.push_back(r.p_high);
    sev.push_back(r.runs ? r.severity : kNaN);
    cex.push_back(r.counterexample ? 1 : 0);
  }
  auto f64 = [&](const char* name, std::vector<double> v, std::vector<std::size_t> shape,
                 const char* units, const char* desc) {
    Column c{name, std::move(v), {}, std::move(shape), units, desc, false, {}};
    t.columns.push_back(std::move(c));
  };
  auto i64 = [&](const char* name, std::vector<std::int64_t> v, const char* desc) {
    Column c{name, {}, std::move(v), {k}, "", desc, true, {}};
    t.columns.push_back(std::move(c));
  };
  i64("sample", sample, "the study's sample index the design was drawn as");
  i64("refined", refined, "1: the Nelder-Mead refinement of that sample");
  f64("moments", moments, {k, 3}, "kg*m^2", "principal moments (the design's body frame)");
  f64("inertia", inertia, {k, 3, 3}, "kg*m^2", "inertia tensor, principal frame");
  f64("n", n, {k, 3}, "", "target axis n, principal frame");
  f64("m", m, {k, 3}, "", "target axis m, principal frame");
  f64("K", K, {k}, "kg*m^2", "gain K, lambda = K omega0^2");
  f64("K_rel", Krel, {k}, "", "K / max principal moment");
  f64("kd", kd, {k}, "N*m*s", "damping gain");
  i64("n_equilibria", neq, "relative equilibria found by the census");
  i64("n_minima", nmin, "equilibria of Morse index 0, the target included");
  i64("n_stable_spurious", nsp, "stable non-target equilibria");
  i64("violates_census", viol, "1: unique_minimum fails by the census");
  i64("runs", runs, "Monte Carlo runs (0: not measured)");
  i64("converged", conv, "runs that converged");
  i64("spurious", spur, "runs at rest away from the target (outcomes 1 and 6)");
  f64("spurious_fraction", sf, {k}, "", "spurious / runs");
  f64("ci_low", lo, {k}, "", "Wilson interval of spurious_fraction, lower");
  f64("ci_high", hi, {k}, "", "Wilson interval of spurious_fraction, upper");
  f64("p_converged", pc, {k}, "", "converged / runs");
  f64("p_low", plo, {k}, "", "Wilson interval of p_converged, lower");
  f64("p_high", phi, {k}, "", "Wilson interval of p_converged, upper");
  f64("severity", sev, {k}, "", "the ranking key: spurious_fraction or 1 - p_converged");
  i64("counterexample", cex, "1: the claim is refuted at the study's confidence");
  t.attrs.push_back({"claim", std::string(name_of(rep.claim))});
  t.attrs.push_back({"p", rep.p});
  t.attrs.push_back({"seed", static_cast<std::int64_t>(rep.seed)});
  t.attrs.push_back({"fresh_seed", static_cast<std::int64_t>(rep.fresh_seed)});
  t.attrs.push_back({"configs", static_cast<std::int64_t>(rep.configs)});
  t.attrs.push_back({"runs_per_config", static_cast<std::int64_t>(rep.runs_per_config)});
  t.attrs.push_back({"violating", static_cast<std::int64_t>(rep.violating)});
  t.attrs.push_back({"counterexamples", static_cast<std::int64_t>(rep.counterexamples)});
  t.attrs.push_back({"confidence", cfg.confidence});
  t.attrs.push_back({"worst_row", std::int64_t{rep.has_worst ? 0 : -1}});
  if (rep.has_worst) {
    const DesignResult& f = rep.worst_fresh;
    t.attrs.push_back({"fresh_runs", static_cast<std::int64_t>(f.runs)});
    t.attrs.push_back({"fresh_converged", static_cast<std::int64_t>(f.converged)});
    t.attrs.push_back({"fresh_spurious", static_cast<std::int64_t>(f.spurious)});
    t.attrs.push_back({"fresh_p_converged", f.p_converged});
    t.attrs.push_back({"fresh_p_low", f.p_low});
    t.attrs.push_back({"fresh_p_high", f.p_high});
    t.attrs.push_back({"fresh_spurious_fraction", f.spurious_fraction});
    t.attrs.push_back({"fresh_ci_low", f.ci_low});
    t.attrs.push_back({"fresh_ci_high", f.ci_high});
  }
  return t;
}

StudyConfig worst_design_config(const FalsifyReport& rep, const StudyConfig& cfg,
                                const std::string& name) {
  const DesignResult& w = rep.worst;
  StudyConfig c = cfg;
  c.name = name;
  c.samples = rep.worst_fresh.runs;
  c.seed = rep.fresh_seed;
  c.sweep.reset();
  c.falsify = FalsifySpec{};
  c.inertia = VectorParam::literal_of(w.design.moments);
  c.inertia_misalignment_deg.reset();
  c.target = TargetKind::fixed;
  c.n = w.design.n;
  c.m = w.design.m;
  c.K = Distribution::literal_of(w.design.K);
  c.K_rel.reset();
  c.kd = Distribution::literal_of(w.design.kd);
  c.model_inertia = ModelInertiaSpec{};  // exact
  return c;
}

std::string worst_design_study(const FalsifyReport& rep, const StudyConfig& cfg,
                               const std::string& name, const std::string& command) {
  const DesignResult& w = rep.worst;
  const DesignResult& f = rep.worst_fresh;
  std::string head;
  head += fmt::format("# The worst design basin falsify found in {} (claim {}):\n", cfg.source_path,
                      name_of(rep.claim));
  head += fmt::format("#   {}\n", command);
  head += fmt::format(
      "# sample {}{}; principal moments [{}, {}, {}], K = {} (K/max = {:.6g}), exact model.\n",
      w.sample, w.refined ? " after Nelder-Mead refinement" : "", w.design.moments[0],
      w.design.moments[1], w.design.moments[2], w.design.K,
      w.design.K / w.design.moments.maxCoeff());
  head += fmt::format(
      "# Census: {} equilibria, {} of Morse index 0, {} stable spurious{}.\n", w.n_equilibria,
      w.n_minima, w.stable_spurious.size(),
      w.stable_spurious.empty()
          ? std::string()
          : fmt::format(" (lowest: alpha [{:.5f}, {:.5f}, {:.5f}], beta [{:.5f}, {:.5f}, {:.5f}], "
                        "U = {:.6g} J)",
                        w.stable_spurious[0].alpha[0], w.stable_spurious[0].alpha[1],
                        w.stable_spurious[0].alpha[2], w.stable_spurious[0].beta[0],
                        w.stable_spurious[0].beta[1], w.stable_spurious[0].beta[2],
                        w.stable_spurious[0].U));
  head += fmt::format(
      "# On the {} runs it was selected with (seed {}): P(converged) = {:.4f} [{:.4f}, {:.4f}].\n",
      w.runs, rep.seed, w.p_converged, w.p_low, w.p_high);
  head += fmt::format(
      "# On {} fresh runs (seed {}; exactly the runs of `basin run` on this file): P(converged) "
      "= {:.4f} [{:.4f}, {:.4f}] ({:g}% Wilson), spurious fraction {:.4f} [{:.4f}, {:.4f}].\n\n",
      f.runs, rep.fresh_seed, f.p_converged, f.p_low, f.p_high, cfg.confidence * 100.0,
      f.spurious_fraction, f.ci_low, f.ci_high);
  return head + resolved_config_toml(worst_design_config(rep, cfg, name));
}

}  // namespace basin
