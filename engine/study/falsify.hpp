// `basin falsify`: an automatic search for counterexamples to a claim about a study's design
// space (docs/MODEL.md#falsify, docs/THEOREM.md). The study's distributions over the plant and
// the control (inertia, misalignment, K or K_rel, kd, control.target) are the space of designs;
// its initial-condition distributions are the runs each design is judged by.
//
// The search, all of it a pure function of (study, FalsifySpec):
//  1. Designs. Design i is drawn exactly as sample i of the study would be (draw_sample: the
//     inertia, target, K and kd streams of (seed, i)), then expressed in the principal frame of
//     its inertia (the body frame is a choice: with Θ = V D Vᵀ the design (D, Vᵀn, Vᵀm) has the
//     same dynamics as (Θ, n, m), and the uniform attitude distribution is invariant).
//  2. Census. find_equilibria on each design: all relative equilibria, Morse index, stability.
//     Claim unique_minimum: a design violates it when a non-target equilibrium is stable
//     (Morse index 0, no unstable eigenvalue) or the target is not. Only violating designs are
//     measured (the census screens). Claim p_converged: every design is measured.
//  3. Monte Carlo. `runs_per_config` runs of each measured design: run_sample on the design as
//     a study with the falsify seed, sample indices 0..M-1. Every design sees the same draws of
//     the initial attitude (relative to its target) and rate: common random numbers, so two
//     designs differ only by the design.
//  4. Refinement. Nelder–Mead from the `refine_designs` worst designs over the free design
//     parameters (log principal moments, a rotation of the target, K or K_rel), kept inside
//     the supports of the study's distributions and physical, with the step-3 runs as the
//     objective (the same draws at every point).
//  5. Fresh estimate. The worst design of steps 3–4 is selected on the runs it was searched
//     with, so its estimate is biased towards failure (docs/FINDINGS.md §7: 0.455 on the
//     searched runs, 0.504 on fresh ones). It is measured again on `fresh_runs` new runs, with
//     seed + 1: exactly the runs `basin run` makes of the study that --write-study writes.
//
// Parallelism: the census is a parallel map over designs and the Monte Carlo a parallel map
// over runs, each writing only its own slot (TBB); all reductions are serial in index order, so
// 1 and N threads give identical reports.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "model/config.hpp"
#include "model/math.hpp"

namespace basin {

// One design, in its principal frame (the body frame in which its inertia is diagonal).
struct Design {
  Vec3 moments = Vec3::Ones();  // principal moments [kg*m^2]
  Vec3 n = Vec3::UnitZ(), m = Vec3::UnitY();
  double K = kDefaultGainK;  // λ = K ω0² [kg*m^2]
  double kd = 1.0;           // [N*m*s]
};

struct StableEquilibrium {
  Vec3 alpha, beta;
  double U = 0.0;  // [J]
};

// A design with its census and, when measured, its Monte Carlo estimate.
struct DesignResult {
  std::uint64_t sample = 0;  // the study's sample index the design was drawn as
  bool refined = false;      // the outcome of a Nelder–Mead refinement of that sample
  Design design;
  // Census.
  int n_equilibria = 0;
  int n_minima = 0;  // Morse index 0, the target included
  bool target_stable = true;
  bool morse_ok = true;
  std::vector<StableEquilibrium> stable_spurious;  // stable non-target equilibria, by U
  bool violates_census = false;                    // unique_minimum fails by the census
  // Monte Carlo (runs = 0: not measured).
  std::uint64_t runs = 0, converged = 0, spurious = 0;  // spurious: outcome 1 or 6
  double p_converged = kNaN, p_low = kNaN, p_high = kNaN;
  double spurious_fraction = kNaN, ci_low = kNaN, ci_high = kNaN;
  // How bad the design is for the claim: the spurious fraction (unique_minimum) or 1 −
  // P(converged) (p_converged); −1 when not measured.
  double severity = -1.0;
  // The claim is refuted at the study's confidence: unique_minimum by the census and a
  // spurious fraction whose Wilson interval excludes 0; p_converged when the Wilson upper
  // bound of P(converged) is below p.
  bool counterexample = false;
};

struct FalsifyOptions {
  FalsifySpec spec;  // the study's [falsify] with the command-line overrides applied
  int threads = 0;   // 0: all cores
  bool quiet = false;
  int equilibria_starts = 200;  // random Newton starts of each census, besides the 24 axes
  // Set from a signal handler: the search stops (runs poll it, designs and blocks of runs check
  // it) and falsify throws Interrupted (io/output_file.hpp).
  const std::atomic<bool>* stop = nullptr;
};

struct FalsifyReport {
  FalsifyClaim claim = FalsifyClaim::unique_minimum;
  double p = 0.0;
  std::uint64_t seed = 0, fresh_seed = 0;
  std::uint64_t configs = 0, runs_per_config = 0;
  std::uint64_t violating = 0;  // designs the census finds violating unique_minimum
  std::uint64_t measured = 0;   // designs measured by Monte Carlo (refinements included)
  std::uint64_t counterexamples = 0;
  // Every sampled design and every refinement, sorted by severity (worst first), then sample.
  std::vector<DesignResult> designs;
  bool has_worst = false;
  DesignResult worst;        // the worst design, on the runs it was selected with
  DesignResult worst_fresh;  // the same design on fresh runs (seed + 1): the unbiased estimate
  double seconds = 0.0;
};

// The study of one design: `base` with the design's fixed inertia (no misalignment), target,
// K and kd, the exact model, no [sweep], and the given seed and number of samples. Its runs
// are the falsify runs (the design's sample j is run j of the search or of the fresh estimate).
StudyConfig design_study(const StudyConfig& base, const Design& d, std::uint64_t seed,
                         std::uint64_t samples);

// The design sample `index` of `cfg` would run, in its principal frame.
Design draw_design(const StudyConfig& cfg, std::uint64_t index);

// Throws ConfigError naming the reason when `cfg` is not a space falsify can search: a
// gyrostat, a [sweep], or a controller model other than "exact".
void check_falsify_space(const StudyConfig& cfg);

// What the command line (`basin falsify --configs ...`) or Python (`basin.falsify(...,
// configs=...)`) changes about a study's [falsify] table.
struct FalsifyOverrides {
  std::optional<std::uint64_t> configs, runs_per_config, refine, refine_designs, fresh_runs, seed;
  std::optional<std::string> claim;  // "unique_minimum" or "p_converged"
  std::optional<double> p;
  std::optional<std::string> refine_method;  // "nelder_mead", "bobyqa", "sbplx", "crs2"
};

// The study's [falsify] with `o` applied, each value checked as the config reader checks its
// key (the same ranges; p only with the claim p_converged). Throws ConfigError naming the key.
FalsifySpec falsify_spec(const StudyConfig& cfg, const FalsifyOverrides& o);

// The search described above. Progress on stderr unless quiet. Memory grows with the designs
// searched, not with the budget: designs are drawn and censused, and runs made, in blocks.
FalsifyReport falsify(const StudyConfig& cfg, const FalsifyOptions& opt);

}  // namespace basin
