#include "study/falsify.hpp"

#include <fmt/core.h>
#include <fmt/ranges.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <nlopt.hpp>
#include <tuple>
#include <type_traits>

#include "dynamics/equilibria.hpp"
#include "io/output_file.hpp"
#include "io/validate.hpp"
#include "model/keywords.hpp"
#include "sampling/target.hpp"
#include "stats/stats.hpp"
#include "study/progress.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"

namespace basin {

namespace {

// Runs `f(i)` for i in [0, n) on the TBB pool; each call writes only its own slot. The first
// exception of any task is carried out and rethrown here (after the loop has drained).
template <class F>
void parallel_map(std::size_t n, F&& f) {
  std::exception_ptr error;
  std::mutex error_mutex;
  oneapi::tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    try {
      f(i);
    } catch (...) {
      const std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
    }
  });
  if (error) std::rethrow_exception(error);
}

// The census of one design (step 2).
void census(const StudyConfig& base, DesignResult& r, int starts) {
  const StudyConfig dcfg = design_study(base, r.design, base.seed, 1);
  const RunInput in = nominal_input(dcfg);
  EquilibriaOptions opt;
  opt.starts = starts;
  opt.seed = 7;
  const EquilibriaReport rep = find_equilibria(in.plant, in.control, opt, in.perturbations);
  r.n_equilibria = static_cast<int>(rep.equilibria.size());
  r.n_minima = 0;
  r.target_stable = false;
  r.morse_ok = rep.morse_ok;
  r.stable_spurious.clear();
  for (const Equilibrium& e : rep.equilibria) {  // sorted by U
    const bool stable = e.morse_index == 0 && e.n_unstable == 0;
    if (e.morse_index == 0) ++r.n_minima;
    if (e.is_target) {
      r.target_stable = r.target_stable || stable;
    } else if (stable) {
      r.stable_spurious.push_back({e.alpha, e.beta, e.U});
    }
  }
  r.violates_census = !r.stable_spurious.empty() || !r.target_stable;
}

// Designs and runs are handled in blocks of this many: memory is that of a block, whatever the
// budget, and a stop request is seen between blocks.
constexpr std::uint64_t kBlock = 4096;

void stop_if_asked(const std::atomic<bool>* stop) {
  if (stop != nullptr && stop->load()) throw Interrupted("the search stopped");
}

// The Monte Carlo of one design on runs [0, runs) of seed `seed` (step 3, 5): the counts only.
// The design is planned as a study of its own and its rows run as `basin run` runs them
// (run_range: the SIMD lanes, kDefaultChunk rows per task), in parallel over the tasks of each
// block; the counts are sums, so the order does not matter.
struct Counts {
  std::uint64_t runs = 0, converged = 0, spurious = 0;
};
Counts monte_carlo(const StudyConfig& base, const Design& d, std::uint64_t seed, std::uint64_t runs,
                   Progress* progress, std::uint64_t* done, const std::atomic<bool>* stop) {
  PlanRequest req;
  req.results_file = false;  // the design's runs are counted, not stored
  const StudyPlan plan = plan_study(design_study(base, d, seed, runs), req);
  Counts c;
  c.runs = runs;
  std::mutex progress_mutex;
  std::uint64_t finished = 0;  // under progress_mutex
  for (std::uint64_t first = 0; first < runs; first += kBlock) {
    const std::uint64_t last = std::min(first + kBlock, runs);
    const std::size_t tasks =
        static_cast<std::size_t>((last - first + kDefaultChunk - 1) / kDefaultChunk);
    std::vector<Batch> batches(tasks);
    parallel_map(tasks, [&](std::size_t t) {
      const std::uint64_t b = first + t * kDefaultChunk;
      batches[t] = run_range(plan, {b, std::min(b + kDefaultChunk, last)}, stop);
      if (progress != nullptr && done != nullptr) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        finished += batches[t].records.size();
        progress->update(*done + finished);
      }
    });
    stop_if_asked(stop);  // an interrupted run leaves its batch short: counted only if not
    for (const Batch& batch : batches)
      for (const RunRecord& rec : batch.records) {
        if (rec.out.outcome == Outcome::converged) ++c.converged;
        if (rec.out.outcome == Outcome::spurious_equilibrium ||
            rec.out.outcome == Outcome::settled_off_target)
          ++c.spurious;
      }
  }
  if (done != nullptr) *done += runs;
  return c;
}

// A design is a study like any other: it must pass validate() as `basin run` of it would
// (study/falsify.hpp: design_study).
std::vector<ConfigIssue> design_issues(const StudyConfig& base, const Design& d) {
  return validate(design_study(base, d, base.seed, 1));
}

void set_estimate(DesignResult& r, const Counts& c, FalsifyClaim claim, double p, double conf) {
  r.runs = c.runs;
  r.converged = c.converged;
  r.spurious = c.spurious;
  const double n = static_cast<double>(c.runs);
  r.p_converged = static_cast<double>(c.converged) / n;
  const stats::Interval w = stats::wilson(c.converged, c.runs, conf);
  r.p_low = w.low;
  r.p_high = w.high;
  r.spurious_fraction = static_cast<double>(c.spurious) / n;
  const stats::Interval s = stats::wilson(c.spurious, c.runs, conf);
  r.ci_low = s.low;
  r.ci_high = s.high;
  if (claim == FalsifyClaim::unique_minimum) {
    r.severity = r.spurious_fraction;
    r.counterexample = r.violates_census && c.spurious > 0 && s.low > 0.0;
  } else {
    r.severity = 1.0 - r.p_converged;
    r.counterexample = w.high < p;
  }
}

// The free parameters of a design and how they map back (step 4). x = (log moments that the
// study varies, rotation vector of the target if the target is random, K or K_rel if varied).
class DesignSpace {
 public:
  DesignSpace(const StudyConfig& cfg, const Design& start) : start_(start) {
    // The moments. Without misalignment the principal frame is the study's body frame, so
    // moment i varies in the support of component i (a literal one stays fixed); with it the
    // principal frame may order them otherwise, and each varies in the box spanned by the
    // supports of the three components.
    const bool misaligned = cfg.inertia_misalignment_deg.has_value();
    double box_lo = kInf, box_hi = 0.0;
    for (const Distribution& d : cfg.inertia.comp) {
      const auto [a, b] = d.support();
      box_lo = std::min(box_lo, a);
      box_hi = std::max(box_hi, b);
    }
    // A choice is a finite set, not an interval: it is not varied (nor is a literal).
    const auto fixed = [](const Distribution& d) {
      return d.is_literal() || d.kind == Distribution::Kind::choice;
    };
    const bool all_fixed = std::all_of(cfg.inertia.comp.begin(), cfg.inertia.comp.end(), fixed);
    for (std::size_t i = 0; i < 3 && !all_fixed; ++i) {
      const Distribution& d = cfg.inertia.comp[i];
      if (!misaligned && fixed(d)) continue;
      const auto [a, b] = d.support();
      free_moments_.push_back(static_cast<int>(i));
      moment_lo_.push_back(std::max(misaligned ? box_lo : a, 1e-300));
      moment_hi_.push_back(misaligned ? box_hi : b);
    }
    vary_target_ = cfg.target == TargetKind::random;
    const Distribution* g = cfg.K_rel ? &*cfg.K_rel : (cfg.K ? &*cfg.K : nullptr);
    vary_gain_ = g != nullptr && !fixed(*g);
    relative_ = cfg.K_rel.has_value();
    if (g != nullptr) std::tie(gain_lo_, gain_hi_) = g->support();
  }

  std::size_t dim() const {
    return free_moments_.size() + (vary_target_ ? 3 : 0) + (vary_gain_ ? 1 : 0);
  }
  std::vector<double> origin() const {
    std::vector<double> x;
    for (const int i : free_moments_) x.push_back(std::log(start_.moments[i]));
    if (vary_target_)
      for (int i = 0; i < 3; ++i) x.push_back(0.0);
    if (vary_gain_) x.push_back(gain_of(start_));
    return x;
  }
  // Initial simplex steps: 15 % in each moment, 0.3 rad of target rotation, 15 % of the gain.
  std::vector<double> steps() const {
    std::vector<double> s;
    s.insert(s.end(), free_moments_.size(), 0.15);
    if (vary_target_) s.insert(s.end(), 3, 0.3);
    if (vary_gain_) s.push_back(0.15 * gain_of(start_));
    return s;
  }
  // The box NLopt's methods search in: the log moments within their supports, the rotation
  // vector within [-pi, pi] per component, the gain within its support (an unbounded side
  // 20 initial steps from the start).
  std::vector<double> lower() const { return bounds(true); }
  std::vector<double> upper() const { return bounds(false); }
  // The design at x, or false when x leaves the space (a moment or the gain outside its
  // support, or moments that are not physical).
  bool design_at(const std::vector<double>& x, Design& d) const {
    d = start_;
    std::size_t k = 0;
    for (std::size_t j = 0; j < free_moments_.size(); ++j) {
      const double v = std::exp(x[k++]);
      if (v < moment_lo_[j] || v > moment_hi_[j]) return false;
      d.moments[free_moments_[j]] = v;
    }
    if (!physical_principal_moments(d.moments)) return false;
    if (vary_target_) {
      const Vec3 v(x[k], x[k + 1], x[k + 2]);
      k += 3;
      const double angle = v.norm();
      if (angle > 0.0) {
        const Mat3 R = axis_angle(v / angle, angle);
        d.n = R * start_.n;
        d.m = R * start_.m;
      }
    }
    const double gain = vary_gain_ ? x[k] : gain_of(start_);
    if (vary_gain_ && (gain < gain_lo_ || gain > gain_hi_)) return false;
    d.K = relative_ ? gain * d.moments.maxCoeff() : gain;
    return true;
  }

 private:
  double gain_of(const Design& d) const { return relative_ ? d.K / d.moments.maxCoeff() : d.K; }
  std::vector<double> bounds(bool low) const {
    std::vector<double> b;
    for (std::size_t j = 0; j < free_moments_.size(); ++j)
      b.push_back(std::log(low ? moment_lo_[j] : moment_hi_[j]));
    if (vary_target_) b.insert(b.end(), 3, low ? -kPi : kPi);
    if (vary_gain_) {
      const double g = gain_of(start_), step = 0.15 * g;
      const double edge = low ? gain_lo_ : gain_hi_;
      b.push_back(std::isfinite(edge) ? edge : g + (low ? -20.0 : 20.0) * step);
    }
    return b;
  }
  Design start_;
  std::vector<int> free_moments_;  // indices of the moments that vary
  std::vector<double> moment_lo_, moment_hi_;
  bool vary_target_ = false, vary_gain_ = false, relative_ = false;
  double gain_lo_ = 0.0, gain_hi_ = kInf;
};

// Nelder–Mead (Lagarias et al. 1998 coefficients 1, 2, 1/2, 1/2) minimising f for `iterations`
// iterations; returns the best vertex. Deterministic; ties keep the earlier vertex.
template <class F>
std::vector<double> nelder_mead(F&& f, std::vector<double> x0, const std::vector<double>& step,
                                std::uint64_t iterations, double& f_best) {
  const std::size_t n = x0.size();
  std::vector<std::vector<double>> x(n + 1, x0);
  std::vector<double> fx(n + 1);
  for (std::size_t i = 0; i < n; ++i) x[i + 1][i] += step[i];
  for (std::size_t i = 0; i <= n; ++i) fx[i] = f(x[i]);
  auto affine = [&](const std::vector<double>& c, const std::vector<double>& w, double t) {
    std::vector<double> y(n);
    for (std::size_t k = 0; k < n; ++k) y[k] = c[k] + t * (w[k] - c[k]);
    return y;
  };
  for (std::uint64_t it = 0; it < iterations; ++it) {
    std::vector<std::size_t> order(n + 1);
    for (std::size_t i = 0; i <= n; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return fx[a] < fx[b]; });
    std::vector<std::vector<double>> xs(n + 1);
    std::vector<double> fs(n + 1);
    for (std::size_t i = 0; i <= n; ++i) {
      xs[i] = x[order[i]];
      fs[i] = fx[order[i]];
    }
    x = xs;
    fx = fs;
    std::vector<double> c(n, 0.0);  // centroid of all but the worst
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t k = 0; k < n; ++k) c[k] += x[i][k] / static_cast<double>(n);
    const std::vector<double> xr = affine(c, x[n], -1.0);
    const double fr = f(xr);
    if (fr < fx[0]) {
      const std::vector<double> xe = affine(c, x[n], -2.0);
      const double fe = f(xe);
      if (fe < fr) {
        x[n] = xe;
        fx[n] = fe;
      } else {
        x[n] = xr;
        fx[n] = fr;
      }
    } else if (fr < fx[n - 1]) {
      x[n] = xr;
      fx[n] = fr;
    } else {
      const bool outside = fr < fx[n];
      const std::vector<double> xc = affine(c, outside ? xr : x[n], 0.5);
      const double fc = f(xc);
      if (fc < (outside ? fr : fx[n])) {
        x[n] = xc;
        fx[n] = fc;
      } else {  // shrink towards the best vertex
        for (std::size_t i = 1; i <= n; ++i) {
          x[i] = affine(x[0], x[i], 0.5);
          fx[i] = f(x[i]);
        }
      }
    }
  }
  std::size_t best = 0;
  for (std::size_t i = 1; i <= n; ++i)
    if (fx[i] < fx[best]) best = i;
  f_best = fx[best];
  return x[best];
}

bool worse(const DesignResult& a, const DesignResult& b) {
  if (a.severity != b.severity) return a.severity > b.severity;
  if (a.violates_census != b.violates_census) return a.violates_census;
  if (a.sample != b.sample) return a.sample < b.sample;
  return a.refined < b.refined;
}

}  // namespace

StudyConfig design_study(const StudyConfig& base, const Design& d, std::uint64_t seed,
                         std::uint64_t samples) {
  StudyConfig c = base;
  c.sweep.reset();
  c.inertia = VectorParam::literal_of(d.moments);
  c.inertia_misalignment_deg.reset();
  c.target = TargetKind::fixed;
  c.n = d.n;
  c.m = d.m;
  c.K = Distribution::literal_of(d.K);
  c.K_rel.reset();
  c.kd = Distribution::literal_of(d.kd);
  c.model_inertia = ModelInertiaSpec{};  // exact
  c.seed = seed;
  c.samples = samples;
  return c;
}

Design draw_design(const StudyConfig& cfg, std::uint64_t index) {
  const RunInput in = draw_sample(cfg, index);
  const Mat3& theta = in.plant.inertia;
  const Mat3 V = principal_axes(theta);
  Design d;
  const Mat3 D = V.transpose() * theta * V;
  d.moments = D.diagonal();
  d.n = V.transpose() * in.control.n;
  d.m = V.transpose() * in.control.m;
  // Exactly orthonormal to rounding of one normalisation (validate() allows 1e-9).
  d.n.normalize();
  d.m = (d.m - d.m.dot(d.n) * d.n).normalized();
  const double w0sq = cfg.omega0 * cfg.omega0;
  d.K = w0sq > 0.0 ? in.control.lambda / w0sq : in.control.lambda;
  d.kd = in.control.kd;
  return d;
}

void check_falsify_space(const StudyConfig& cfg) {
  const std::string where = cfg.source_path.empty() ? std::string("the study") : cfg.source_path;
  if (cfg.gyrostat)
    throw ConfigError(where +
                      ": basin falsify searches rigid-body designs; this study is a "
                      "gyrostat (its wheels are not part of the design space)");
  if (cfg.sweep)
    throw ConfigError(where +
                      ": basin falsify takes the study's distributions as the design "
                      "space; remove the [sweep] (or give its parameter a distribution)");
  if (cfg.model_inertia.kind != ModelInertiaSpec::Kind::exact)
    throw ConfigError(where +
                      ": basin falsify needs control.model_inertia = \"exact\": the "
                      "census of a design is that of its exact model");
  if (cfg.omega0 <= 0.0) throw ConfigError(where + ": basin falsify needs an orbit (omega0 > 0)");
  if (cfg.inertia_products)
    throw ConfigError(where +
                      ": basin falsify's design space is principal moments and a misalignment "
                      "(plant.inertia_misalignment_deg); it does not search over "
                      "plant.inertia_products, so remove them or give a misalignment instead");
}

FalsifySpec falsify_spec(const StudyConfig& cfg, const FalsifyOverrides& o) {
  // The ranges of the [falsify] keys (io/config_schema.cpp): counts up to 2^40, a seed below
  // 2^63, p in (0, 1).
  constexpr std::uint64_t kMaxCount = std::uint64_t{1} << 40;
  const auto count = [](const char* key, const std::optional<std::uint64_t>& v, std::uint64_t lo,
                        std::uint64_t& into) {
    if (!v) return;
    if (*v < lo || *v > kMaxCount)
      throw ConfigError(
          fmt::format("falsify.{} = {}: must be an integer in [{}, 2^40]", key, *v, lo));
    into = *v;
  };
  FalsifySpec spec = cfg.falsify;
  count("configs", o.configs, 1, spec.configs);
  count("runs_per_config", o.runs_per_config, 1, spec.runs_per_config);
  count("refine", o.refine, 0, spec.refine);
  count("refine_designs", o.refine_designs, 0, spec.refine_designs);
  count("fresh_runs", o.fresh_runs, 1, spec.fresh_runs);
  if (o.seed) {
    if (*o.seed > (std::uint64_t{1} << 63) - 1)
      throw ConfigError(fmt::format("falsify.seed = {}: must be below 2^63", *o.seed));
    spec.seed = *o.seed;
  }
  if (o.claim) {
    const auto claim = parse_keyword<FalsifyClaim>(*o.claim);
    if (!claim)
      throw ConfigError(fmt::format("falsify.claim = \"{}\": must be one of {}", *o.claim,
                                    fmt::join(keyword_names<FalsifyClaim>(), ", ")));
    spec.claim = *claim;
  }
  if (o.refine_method) {
    const auto m = parse_keyword<RefineMethod>(*o.refine_method);
    if (!m)
      throw ConfigError(fmt::format("falsify.refine_method = \"{}\": must be one of {}",
                                    *o.refine_method,
                                    fmt::join(keyword_names<RefineMethod>(), ", ")));
    spec.refine_method = *m;
  }
  if (o.p) {
    if (spec.claim != FalsifyClaim::p_converged)
      throw ConfigError(
          "falsify.p is the probability of the claim p_converged (P(converged) >= p); set the "
          "claim p_converged too");
    if (!(*o.p > 0.0 && *o.p < 1.0))
      throw ConfigError(fmt::format("falsify.p = {}: must be in (0, 1)", *o.p));
    spec.p = *o.p;
  }
  return spec;
}

namespace {

// Steps 1–2: the designs and their census, a block at a time.
std::vector<DesignResult> census_designs(const StudyConfig& cfg, const FalsifyOptions& opt) {
  const FalsifySpec& spec = opt.spec;
  std::vector<DesignResult> designs;
  Progress progress("census", spec.configs, 0, !opt.quiet);
  std::atomic<std::uint64_t> done{0};
  std::mutex progress_mutex;
  for (std::uint64_t first = 0; first < spec.configs; first += kBlock) {
    const std::size_t n = static_cast<std::size_t>(std::min(kBlock, spec.configs - first));
    designs.resize(static_cast<std::size_t>(first) + n);
    parallel_map(n, [&](std::size_t j) {
      if (opt.stop != nullptr && opt.stop->load()) return;
      const std::size_t i = static_cast<std::size_t>(first) + j;
      DesignResult& r = designs[i];
      r.sample = i;
      r.design = draw_design(cfg, i);
      if (const std::vector<ConfigIssue> issues = design_issues(cfg, r.design); !issues.empty())
        throw ConfigError(fmt::format(
            "{}: design {} (what sample {} draws of inertia, target and gains) is not a study "
            "basin runs: `{}`: {}; narrow the study's distributions",
            cfg.source_path.empty() ? std::string("the study") : cfg.source_path, i, i,
            issues.front().key, issues.front().message));
      census(cfg, r, opt.equilibria_starts);
      const std::uint64_t f = ++done;
      if (f % 8 == 0) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        progress.update(f);
      }
    });
    stop_if_asked(opt.stop);
  }
  progress.finish(spec.configs);
  return designs;
}

// Step 3: the Monte Carlo of the designs the claim needs measured; returns their indices.
std::vector<std::size_t> measure_designs(const StudyConfig& cfg, const FalsifyOptions& opt,
                                         std::uint64_t seed, std::vector<DesignResult>& designs) {
  const FalsifySpec& spec = opt.spec;
  std::vector<std::size_t> measure;
  for (std::size_t i = 0; i < designs.size(); ++i)
    if (spec.claim == FalsifyClaim::p_converged || designs[i].violates_census) measure.push_back(i);
  const std::uint64_t total = measure.size() * spec.runs_per_config;
  Progress progress("monte carlo", total, 0, !opt.quiet && total > 0);
  std::uint64_t done = 0;
  for (const std::size_t i : measure) {
    const Counts c =
        monte_carlo(cfg, designs[i].design, seed, spec.runs_per_config, &progress, &done, opt.stop);
    set_estimate(designs[i], c, spec.claim, spec.p, cfg.confidence);
  }
  if (total > 0) progress.finish(total);
  return measure;
}

// Minimises f from x0 by `method` within `budget` evaluations (NLopt) or `iterations`
// (Nelder–Mead); returns the best point evaluated. NLopt's stochastic CRS2 is seeded, so the
// search is reproducible.
template <class F>
std::vector<double> minimise(RefineMethod method, F&& f, const DesignSpace& space,
                             std::uint64_t iterations, std::uint64_t seed) {
  std::vector<double> x = space.origin();
  if (method == RefineMethod::nelder_mead) {
    double f_best = 0.0;
    return nelder_mead(f, x, space.steps(), iterations, f_best);
  }
  const nlopt::algorithm alg = method == RefineMethod::bobyqa  ? nlopt::LN_BOBYQA
                               : method == RefineMethod::sbplx ? nlopt::LN_SBPLX
                                                               : nlopt::GN_CRS2_LM;
  nlopt::opt o(alg, static_cast<unsigned>(x.size()));
  o.set_lower_bounds(space.lower());
  o.set_upper_bounds(space.upper());
  if (alg != nlopt::GN_CRS2_LM) o.set_initial_step(space.steps());
  o.set_maxeval(static_cast<int>(
      std::min<std::uint64_t>(x.size() + 1 + 2 * iterations, std::uint64_t{1} << 30)));
  std::vector<double> best = x;
  double f_best = kInf;
  // The objective through NLopt's C callback: an exception of f (a stop request) must not cross
  // the C code; it stops the optimiser and is rethrown here.
  struct Objective {
    std::remove_reference_t<F>* f;
    std::vector<double>* best;
    double* f_best;
    std::exception_ptr error;
  } obj{&f, &best, &f_best, nullptr};
  o.set_min_objective(
      [](const std::vector<double>& y, std::vector<double>&, void* data) {
        auto* ob = static_cast<Objective*>(data);
        double v = 0.0;
        try {
          v = (*ob->f)(y);
        } catch (...) {
          ob->error = std::current_exception();
          throw nlopt::forced_stop();
        }
        if (v < *ob->f_best) {
          *ob->f_best = v;
          *ob->best = y;
        }
        return v;
      },
      &obj);
  nlopt::srand(seed);
  double f_end = 0.0;
  try {
    (void)o.optimize(x, f_end);
  } catch (const nlopt::roundoff_limited&) {
    // the best point seen so far stands
  } catch (const nlopt::forced_stop&) {
  }
  if (obj.error) std::rethrow_exception(obj.error);
  return best;
}

// Step 4: refinement of the `refine_designs` worst measured designs (sorted worst first in
// `all`); returns the refined designs, each censused and measured like the others.
std::vector<DesignResult> refine_designs(const StudyConfig& cfg, const FalsifyOptions& opt,
                                         std::uint64_t seed, const std::vector<DesignResult>& all,
                                         std::size_t measured) {
  const FalsifySpec& spec = opt.spec;
  std::vector<DesignResult> refined;
  const std::size_t n_refine =
      spec.refine == 0 ? 0 : std::min<std::size_t>(spec.refine_designs, measured);
  for (std::size_t k = 0; k < n_refine && k < all.size(); ++k) {
    const DesignResult& from = all[k];
    if (from.severity <= 0.0) break;  // nothing to climb from
    const DesignSpace space(cfg, from.design);
    if (space.dim() == 0) break;
    if (!opt.quiet)
      fmt::print(stderr, "refine: sample {} ({} parameters, {} {}, {} runs each)\n", from.sample,
                 space.dim(), spec.refine,
                 spec.refine_method == RefineMethod::nelder_mead
                     ? "Nelder-Mead iterations"
                     : fmt::format("{} budget (dim + 1 + 2 refine evaluations)",
                                   name_of(spec.refine_method)),
                 spec.runs_per_config);
    std::uint64_t evaluations = 0;
    auto objective = [&](const std::vector<double>& x) {
      Design d;
      // Outside the space, or no valid study: worse than any design.
      if (!space.design_at(x, d) || !design_issues(cfg, d).empty()) return 2.0;
      ++evaluations;
      const Counts c = monte_carlo(cfg, d, seed, spec.runs_per_config, nullptr, nullptr, opt.stop);
      DesignResult r;
      set_estimate(r, c, spec.claim, spec.p, cfg.confidence);
      return -r.severity;
    };
    const std::vector<double> x =
        minimise(spec.refine_method, objective, space, spec.refine, seed + from.sample);
    DesignResult r;
    r.sample = from.sample;
    r.refined = true;
    space.design_at(x, r.design);
    census(cfg, r, opt.equilibria_starts);
    const Counts c =
        monte_carlo(cfg, r.design, seed, spec.runs_per_config, nullptr, nullptr, opt.stop);
    set_estimate(r, c, spec.claim, spec.p, cfg.confidence);
    if (!opt.quiet)
      fmt::print(stderr, "refine: sample {}: severity {:.4f} -> {:.4f} ({} evaluations)\n",
                 from.sample, from.severity, r.severity, evaluations);
    refined.push_back(r);
  }
  return refined;
}

}  // namespace

FalsifyReport falsify(const StudyConfig& cfg, const FalsifyOptions& opt) {
  check_falsify_space(cfg);
  const auto t0 = std::chrono::steady_clock::now();
  const FalsifySpec& spec = opt.spec;
  const int threads =
      opt.threads > 0 ? opt.threads : static_cast<int>(oneapi::tbb::info::default_concurrency());
  oneapi::tbb::global_control gc(oneapi::tbb::global_control::max_allowed_parallelism,
                                 static_cast<std::size_t>(threads));
  FalsifyReport rep;
  rep.claim = spec.claim;
  rep.p = spec.p;
  rep.seed = spec.seed.value_or(cfg.seed);
  rep.fresh_seed = rep.seed + 1;
  rep.configs = spec.configs;
  rep.runs_per_config = spec.runs_per_config;

  std::vector<DesignResult> designs = census_designs(cfg, opt);
  for (const DesignResult& r : designs) rep.violating += r.violates_census ? 1 : 0;
  const std::vector<std::size_t> measured = measure_designs(cfg, opt, rep.seed, designs);
  std::vector<DesignResult> all = designs;
  std::stable_sort(all.begin(), all.end(), worse);
  const std::vector<DesignResult> refined =
      refine_designs(cfg, opt, rep.seed, all, measured.size());
  all.insert(all.end(), refined.begin(), refined.end());
  std::stable_sort(all.begin(), all.end(), worse);
  for (const DesignResult& r : all) {
    rep.measured += r.runs > 0 ? 1 : 0;
    rep.counterexamples += r.counterexample ? 1 : 0;
  }

  // 5. The worst design again, on fresh runs.
  if (!all.empty() && all.front().runs > 0) {
    rep.has_worst = true;
    rep.worst = all.front();
    rep.worst_fresh = rep.worst;
    Progress progress("fresh runs", spec.fresh_runs, 0, !opt.quiet);
    std::uint64_t done = 0;
    const Counts c = monte_carlo(cfg, rep.worst.design, rep.fresh_seed, spec.fresh_runs, &progress,
                                 &done, opt.stop);
    progress.finish(spec.fresh_runs);
    set_estimate(rep.worst_fresh, c, spec.claim, spec.p, cfg.confidence);
  }
  rep.designs = std::move(all);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace basin
