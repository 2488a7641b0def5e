#include "study/estimate.hpp"

#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/task_arena.h>

#include <cmath>
#include <limits>
#include <map>
#include <span>

#include "io/output_file.hpp"
#include "model/math.hpp"
#include "run/lanes.hpp"

namespace basin {

namespace {

constexpr std::size_t kChunk = 16;  // points integrated together (the lane kernels' batch)

// What the runs of one estimator gave, by the bits of their points (the failures' rows).
struct RunMemo {
  struct Entry {
    double metric;
    Outcome outcome;
  };
  std::map<std::vector<double>, Entry> by_point;
  std::uint64_t runs = 0;
  static std::vector<double> key(const Eigen::VectorXd& u) {
    return std::vector<double>(u.data(), u.data() + u.size());
  }
};

// The score of every point of a batch: unphysical points score lowest without a run, the
// others are drawn in order and integrated in chunks on the pool (each result is the one
// integrate_run gives alone, whatever the chunk: run/lanes.hpp).
class StudyScore {
 public:
  StudyScore(const StudyConfig& cfg, const NormalImage& im, const FailureCondition& f,
             const EstimateOptions& opt, RunMemo& memo)
      : cfg_(cfg), im_(im), f_(f), opt_(opt), memo_(memo) {}

  void operator()(const std::vector<Point>& u, std::vector<double>& g) const {
    std::vector<std::size_t> at;
    std::vector<RunInput> inputs;
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (!physical_at_point(cfg_, im_, u[i])) {
        g[i] = std::numeric_limits<double>::lowest();
        continue;
      }
      at.push_back(i);
      inputs.push_back(input_at_point(cfg_, im_, u[i], opt_.index));
      inputs.back().stop = opt_.stop;
    }
    std::vector<RunResult> results(inputs.size());
    integrate_in_chunks(inputs, results);
    for (std::size_t k = 0; k < at.size(); ++k) {
      if (results[k].interrupted) throw Interrupted("the estimate stopped");
      g[at[k]] = failure_score(f_, results[k], cfg_);
      memo_.by_point[RunMemo::key(u[at[k]])] = {failure_metric(f_, results[k]), results[k].outcome};
    }
    memo_.runs += at.size();
  }

 private:
  void integrate_in_chunks(const std::vector<RunInput>& in, std::vector<RunResult>& out) const {
    const std::size_t chunks = (in.size() + kChunk - 1) / kChunk;
    auto job = [&](std::size_t c) {
      const std::size_t first = c * kChunk, n = std::min(kChunk, in.size() - first);
      integrate_runs(std::span<const RunInput>(in.data() + first, n),
                     std::span<RunResult>(out.data() + first, n));
    };
    const int threads = opt_.threads > 0 ? opt_.threads : oneapi::tbb::task_arena::automatic;
    oneapi::tbb::task_arena arena(threads);
    arena.execute([&] { oneapi::tbb::parallel_for(std::size_t{0}, chunks, job); });
  }

  const StudyConfig& cfg_;
  const NormalImage& im_;
  const FailureCondition& f_;
  const EstimateOptions& opt_;
  RunMemo& memo_;
};

// P(fail) = P_u(fail and physical) / P_u(physical): the estimate divided, the c.o.v.s added.
void condition_on_physical(RareEstimate& e, double q, double q_cov) {
  if (q >= 1.0) return;
  e.p = std::min(1.0, e.p / q);  // a sample may hold no unphysical point: P_u(fail, S) ≤ q
  e.cov = std::sqrt(e.cov * e.cov + q_cov * q_cov);
  set_confidence_interval(e);
}

void add_failures(EstimateReport& rep, const RareEstimate& e, const RunMemo& memo) {
  for (std::size_t i = 0; i < e.failures.size(); ++i) {
    FailurePoint p;
    p.method = e.method;
    p.u = e.failures[i];
    p.score = e.failure_scores[i];
    const RunMemo::Entry& m = memo.by_point.at(RunMemo::key(p.u));
    p.metric = m.metric;
    p.outcome = m.outcome;
    rep.failures.push_back(std::move(p));
  }
}

}  // namespace

EstimateReport estimate_failure(const StudyConfig& cfg, const FailureCondition& failure,
                                const EstimateOptions& opt) {
  EstimateReport rep;
  rep.failure = failure;
  rep.image = normal_image(cfg);
  rep.confidence = cfg.confidence;
  rep.physical = physical_fraction(cfg, opt.seed, opt.physical_draws, &rep.physical_cov);
  const int d = rep.image.dimension();
  auto finish = [&](RareEstimate e, const RunMemo& memo) {
    condition_on_physical(e, rep.physical, rep.physical_cov);
    add_failures(rep, e, memo);
    rep.runs.push_back(memo.runs);
    rep.estimates.push_back(std::move(e));
  };
  if (opt.subset) {
    RunMemo memo;
    SubsetOptions so;
    so.samples_per_level = opt.samples_per_level;
    so.p0 = opt.p0;
    so.adapt_proposal = true;  // a study's failure sets are narrow (docs/STATISTICS.md)
    so.seed = opt.seed;
    so.confidence = cfg.confidence;
    finish(subset_simulation(d, StudyScore(cfg, rep.image, failure, opt, memo), so), memo);
  }
  if (opt.cross_entropy) {
    RunMemo memo;
    CrossEntropyOptions co;
    co.samples_per_level = opt.samples_per_level;
    co.final_samples = 2 * opt.samples_per_level;
    co.rho = opt.p0;
    co.seed = opt.seed;
    co.confidence = cfg.confidence;
    finish(cross_entropy_is(d, StudyScore(cfg, rep.image, failure, opt, memo), co), memo);
  }
  return rep;
}

RunRecord run_at_point(const StudyConfig& cfg, const NormalImage& image, const Eigen::VectorXd& u,
                       std::uint64_t index, const FailureCondition& failure, double* score) {
  RunRecord rec;
  if (!physical_at_point(cfg, image, u)) {
    *score = std::numeric_limits<double>::lowest();
    return rec;
  }
  const RunInput in = input_at_point(cfg, image, u, index, &rec);
  const RunResult r = integrate_run(in);
  rec.out = r;
  *score = failure_score(failure, r, cfg);
  return rec;
}

}  // namespace basin
