// basin_bench: the cost of closed-loop runs against plain odeint loops, on the reference case of
// docs/MODEL.md#reference-case: law (1.4), Θ = diag(4,5,6), ω0 = 1, kd = 1, K = 13, n = e3,
// m = e2, Haar-uniform attitudes, ω1(0) ~ N(0, σ²) per component (σ = 0 by default), τ = 200,
// rtol 1e-10, atol 1e-12.
//
// The baseline is the plain loop: a hand-written 9-component right-hand side (ω1, α, β)
// integrated by odeint's integrate_adaptive(make_controlled(1e-12, 1e-10, runge_kutta_dopri5))
// to the horizon, with an observer that computes the two angle errors and |ω1| and checks for
// non-finite values (bench_common.hpp, PlainWatch); compiled with the flags of the engine. Every
// variant is timed over all the runs (whole-loop wall time, the states drawn before timing), in
// `--repeat` interleaved rounds, the fastest of each kept, and every ratio is to the baseline of
// the same invocation (the machine may be shared: compare ratios, not microseconds across runs).
//
// Table 1: integrate_run per method, early stop on (a study's default) and, for dopri5, off, and
// integrate_runs (the runs in SIMD lanes) at each width.
// Table 2 (--kind-runs): every other loop kind (sampled, saturated, gyrostat, eccentric, PD), each
// with its own plain loop (bench_kinds.cpp).
// Table 3 (--whole-rows): the whole `basin run` process of the reference case, 1 and 2 threads.
// Table 4 (--flops): the lane kernel's FLOP rate against the FMA peak (bench_flops.cpp).
// Table 5 (--study-samples): the runner run_study in this process with 1 and 2 threads.
// Table 6 (--method-table): every adaptive method at rtol 1e-3 ... 1e-13.
// Table 7 (--sampled-runs): sampled-data control with rkf78 at periods from 1 s to 0.01 s.
//
//   basin_bench [--runs N] [--repeat R] [--seed S] [--omega-sigma SIGMA] [--only TEXT]
//               [--kind-runs M] [--kind TEXT] [--whole-rows M] [--flops true|false]
//               [--study-samples M] [--method-table] [--sampled-runs M]
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "dynamics/closed_loop.hpp"
#include "io/config_reader.hpp"
#include "perturb/sampled_control.hpp"
#include "run/lanes.hpp"
#include "run/odeint.hpp"
#include "run/run.hpp"
#include "run/steppers.hpp"
#include "study/runner.hpp"

namespace {

namespace odeint = boost::numeric::odeint;
using namespace bench;

// The plain loop's state and right-hand side, written by hand for this case (n = e3, m = e2,
// Θ = Θ̂ = diag(A, B, C)): x = (ω1, α, β), ω = ω1 + ω0 β,
//   M = −kd ω1 − 3ω0² α×Θn + ω0² β×Θm + λ m×β,
//   Θ ω1' = M − ω×Θω + 3ω0² α×Θα − ω0 Θ(β×ω1),   α' = α×ω1,   β' = β×ω1.
using Plain = std::array<double, 9>;

struct PlainRhs {
  std::int64_t* count;
  void operator()(const Plain& x, Plain& d, double /*t*/) const {
    ++*count;
    rigid_rates(x.data(), law14(x.data()), d.data());
  }
};

// The baseline: odeint used the plain way, to the full horizon.
RunStats baseline_run(const State& x0, double angle_tol) {
  std::int64_t rhs = 0;
  Plain x{};
  std::copy(x0.begin(), x0.begin() + 9, x.begin());
  PlainWatch watch{angle_tol};
  odeint::integrate_adaptive(
      odeint::make_controlled(kAtol, kRtol, odeint::runge_kutta_dopri5<Plain>()), PlainRhs{&rhs}, x,
      0.0, kTFinal, 0.1, [&watch](const Plain& y, double t) { watch(y, t); });
  return watch.stats(rhs, 1);
}

// The same case as a study for the real runner (the method left to the default when empty).
std::string study_toml(std::uint64_t samples, double omega_sigma, const std::string& method) {
  std::string s = "[study]\nname = \"bench\"\nsamples = " + std::to_string(samples) +
                  "\nseed = 1979\n\n[plant]\nmodel = \"rigid\"\ninertia = [4.0, 5.0, 6.0]\n\n"
                  "[control]\nlaw = \"full_state\"\nn = [0.0, 0.0, 1.0]\nm = [0.0, 1.0, 0.0]\n"
                  "K = 13.0\nkd = 1.0\n\n[initial]\nattitude = \"uniform\"\n";
  if (omega_sigma > 0.0)
    s += "omega_rel = { dist = \"normal\", mean = 0.0, sigma = " + std::to_string(omega_sigma) +
         " }\n";
  else
    s += "omega_rel = [0.0, 0.0, 0.0]\n";
  s += "\n[integrator]\nrtol = 1e-10\natol = 1e-12\nt_final = 200.0\n";
  if (!method.empty()) s += "method = \"" + method + "\"\n";
  return s;
}

// Whole wall time of run_study (best of `repeat`), per row.
double time_study(const basin::StudyConfig& cfg, const std::string& out, int threads, int repeat) {
  double best = 1e300;
  for (int r = 0; r < repeat; ++r) {
    basin::RunnerOptions opt;
    opt.output = out;
    opt.threads = threads;
    opt.overwrite = true;
    opt.quiet = true;
    const auto t0 = std::chrono::steady_clock::now();
    basin::run_study(cfg, opt);
    const std::chrono::duration<double> el = std::chrono::steady_clock::now() - t0;
    best = std::min(best, el.count());
  }
  return 1e6 * best / static_cast<double>(cfg.samples);
}

// Wall time of the whole `basin run` process (start-up, runs, tables, file) on `toml` with
// `threads` threads; < 0 when it failed.
double time_basin_run(const std::string& basin, const std::string& toml, const std::string& out,
                      int threads) {
  const std::string cmd = "'" + basin + "' run '" + toml + "' -o '" + out +
                          "' --overwrite --quiet -j " + std::to_string(threads) + " > /dev/null";
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  const std::chrono::duration<double> el = std::chrono::steady_clock::now() - t0;
  return rc == 0 ? el.count() : -1.0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"basin_bench: cost of closed-loop runs against plain odeint loops"};
  int runs = 2000, repeat = 3;
  std::uint64_t seed = 1979;
  double omega_sigma = 0.0;
  int study_samples = 2000, sampled_runs = 0, kind_runs = 200, whole_rows = 20000;
  bool flops = true;
  std::string only, kind_only;
  bool method_table = false;
  app.add_option("--runs", runs, "number of runs (random initial states)")
      ->check(CLI::PositiveNumber);
  app.add_option("--repeat", repeat, "time each variant this many times, report the fastest")
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "seed of the initial states");
  app.add_option("--omega-sigma", omega_sigma, "sigma of each omega_rel component [rad/s]")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--study-samples", study_samples,
                 "samples of the run_study table with 1 and 2 threads (0: leave it out)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--sampled-runs", sampled_runs, "runs of the sampled-data table (0: leave it out)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--kind-runs", kind_runs,
                 "runs of each loop kind in the loop-kinds table (0: leave it out)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--kind", kind_only, "time only the loop kinds whose name contains this text");
  app.add_option("--whole-rows", whole_rows,
                 "rows of the whole `basin run` of the reference case, 1 and 2 threads (0: leave "
                 "it out)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--flops", flops, "the lane kernel's FLOP rate against the FMA peak (true/false)");
  app.add_option("--only", only,
                 "time only the variants whose name contains this text (the plain loop always)");
  app.add_flag("--method-table", method_table,
               "also time every adaptive method at rtol 1e-3 ... 1e-13 (atol = rtol / 100): the "
               "measurements behind method = \"auto\"");
  CLI11_PARSE(app, argc, argv);

  const basin::RunInput base = nominal_input();
  const std::vector<State> xs =
      draw_states(static_cast<std::size_t>(runs), seed, omega_sigma, base.control);

  auto run_variant = [&](basin::Method method, bool early) {
    return [&base, method, early](const State& x0) {
      basin::RunInput in = base;
      in.x0 = x0;
      in.integrator.method = method;
      in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = early;
      const basin::RunResult r = basin::integrate_run(in);
      return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
    };
  };
  const double tol = base.convergence.angle_tol;
  std::vector<Variant> variants = {
      {"plain loop: odeint dopri5, 9-component RHS",
       [&](const State& x0) { return baseline_run(x0, tol); }},
      {"integrate_run dopri5, full horizon", run_variant(basin::Method::dopri5, false)},
  };
  for (const auto& k : basin::keywords<basin::Method>()) {
    if (basin::is_fixed_step(k.value)) continue;
    variants.push_back(
        {std::string("integrate_run ") + k.name + ", early stop", run_variant(k.value, true)});
  }
  // integrate_runs: the same runs in SIMD lanes (run/lanes.hpp), each width this CPU has.
  auto lanes_variant = [&base](basin::Method method, int width) {
    return [&base, method, width](const std::vector<State>& x0s) {
      std::vector<basin::RunInput> ins(x0s.size(), base);
      for (std::size_t i = 0; i < x0s.size(); ++i) {
        ins[i].x0 = x0s[i];
        ins[i].integrator.method = method;
      }
      std::vector<basin::RunResult> rs(ins.size());
      basin::integrate_runs(ins, rs, width);
      std::vector<RunStats> out(rs.size());
      for (std::size_t i = 0; i < rs.size(); ++i)
        out[i] = RunStats{rs[i].n_steps, rs[i].n_rhs, static_cast<int>(rs[i].outcome)};
      return out;
    };
  };
  for (const basin::Method method : {basin::Method::auto_, basin::Method::dopri5})
    for (const auto& [width, isa] :
         {std::pair{8, "avx512"}, std::pair{4, "avx2"}, std::pair{1, "scalar"}}) {
      if (width > basin::lane_width()) continue;
      variants.push_back({std::string("integrate_runs ") + basin::method_name(method) + ", " +
                              std::to_string(width) + " lanes (" + isa + ")",
                          nullptr, lanes_variant(method, width)});
    }

  std::printf(
      "basin_bench: full_state, Theta = diag(4,5,6), omega0 = 1, kd = 1, K = 13, n = e3, m = e2\n"
      "  %d runs, uniform attitudes, omega_rel ~ N(0, %g^2) per component, seed %llu\n"
      "  tau = %g, rtol = %g, atol = %g, angle_tol = 0.1 deg; 1 thread, best of %d rounds\n\n",
      runs, omega_sigma, static_cast<unsigned long long>(seed), kTFinal, kRtol, kAtol, repeat);
  std::printf("| %-44s | %9s | %9s | %9s | %7s | %s |\n", "variant", "us/run", "RHS/run",
              "steps/run", "ratio", "outcomes");
  std::printf("| --- | ---: | ---: | ---: | ---: | --- |\n");
  // The variants, the plain loop first, in interleaved rounds (measure_rounds).
  std::vector<const Variant*> selected;
  for (const Variant& v : variants)
    if (selected.empty() || v.name.find(only) != std::string::npos) selected.push_back(&v);
  const std::vector<Measured> times = measure_rounds(selected, xs, repeat);
  std::vector<std::pair<const Variant*, Measured>> rows;
  for (std::size_t i = 0; i < selected.size(); ++i) rows.emplace_back(selected[i], times[i]);
  const double baseline_us = rows.front().second.us_per_run;
  for (const auto& [v, m] : rows) {
    const std::string outcomes = outcome_list(m);
    std::printf("| %-44s | %9.1f | %9.0f | %9.1f | %6.2fx | %s |\n", v->name.c_str(), m.us_per_run,
                m.rhs, m.steps, baseline_us / m.us_per_run, outcomes.c_str());
  }
  std::fflush(stdout);
  std::printf(
      "\nratio = plain loop us/run / variant us/run; every variant timed in %d interleaved rounds\n"
      "(each round times each once), its fastest kept. The plain loop's outcome is 'converged'\n"
      "if its last error above tolerance is before the horizon (no rest or certificate logic).\n",
      repeat);

  if (kind_runs > 0) kinds_table(kind_runs, repeat, seed, kind_only);

  if (whole_rows > 0) {
    // The whole `basin run` process of the reference case (start-up, runs, tables, the HDF5
    // file), 1 and 2 threads in interleaved rounds, the fastest of each.
    namespace fs = std::filesystem;
    const fs::path dir =
        fs::temp_directory_path() / ("basin_bench_run_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const std::string toml = (dir / "whole.toml").string(), h5 = (dir / "whole.h5").string();
    std::ofstream(toml) << study_toml(static_cast<std::uint64_t>(whole_rows), omega_sigma, "");
    const std::string basin = (fs::absolute(fs::path(argv[0])).parent_path() / "basin").string();
    // The plain loop is timed again in the same rounds (each round: the plain loop over the
    // runs of table 1, then basin run with 1 and 2 threads), so that the ratio compares
    // timings from the same stretches of the machine's time, as in the other tables.
    double best[2] = {1e300, 1e300}, plain_best = 1e300;
    std::vector<RunStats> plain_out;
    for (int r = 0; r < repeat; ++r) {
      plain_best = std::min(plain_best, time_once(variants.front(), xs, plain_out));
      for (const int threads : {1, 2}) {
        const double sec = time_basin_run(basin, toml, h5, threads);
        if (sec > 0.0) best[threads - 1] = std::min(best[threads - 1], sec);
      }
    }
    const double plain_us = 1e6 * plain_best / static_cast<double>(xs.size());
    std::printf(
        "\nbasin run (the whole process: start-up, runs, tables, HDF5 file), %d rows of the "
        "reference case,\ndefault method; best of %d interleaved rounds\n",
        whole_rows, repeat);
    std::printf("| %-44s | %9s | %7s | %8s |\n", "basin run", "us/row", "ratio", "scaling");
    std::printf("| --- | ---: | ---: | ---: |\n");
    for (const int threads : {1, 2}) {
      const double us = 1e6 * best[threads - 1] / whole_rows;
      const std::string name = "basin run, " + std::to_string(whole_rows) + " rows, " +
                               std::to_string(threads) + " thread" + (threads > 1 ? "s" : "");
      std::printf("| %-44s | %9.1f | %6.2fx | %7.2fx |\n", name.c_str(), us, plain_us / us,
                  best[0] / best[threads - 1]);
    }
    std::printf(
        "\nus/row = wall time / rows; ratio = the plain loop's us/run, timed in the same rounds "
        "(%.1f us/run) / us/row;\nscaling = 1-thread time / this time.\n",
        plain_us);
    std::fflush(stdout);
    fs::remove_all(dir);
  }

  if (flops) flops_table(std::min(runs, 400), repeat, seed);

  if (study_samples > 0) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::temp_directory_path() / ("basin_bench_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    std::printf(
        "\nrun_study (sampling, journal, HDF5), %d samples of the same case, whole wall time,"
        " best of %d\n",
        study_samples, repeat);
    std::printf("| %-44s | %9s | %7s | %8s |\n", "runner", "us/row", "ratio", "scaling");
    std::printf("| --- | ---: | ---: | ---: |\n");
    for (const std::string method : {"", "dopri5", "rkf78"}) {
      const basin::StudyConfig cfg = basin::parse_study_config(
          study_toml(static_cast<std::uint64_t>(study_samples), omega_sigma, method),
          (dir / "bench.toml").string());
      double one = 0.0;
      for (const int threads : {1, 2}) {
        const double us = time_study(cfg, (dir / "bench.h5").string(), threads, repeat);
        if (threads == 1) one = us;
        const std::string name =
            "run_study, method " +
            (method.empty()
                 ? std::string("default (") + basin::method_name(cfg.integrator.method) + ")"
                 : method) +
            ", " + std::to_string(threads) + " thread" + (threads > 1 ? "s" : "");
        std::printf("| %-44s | %9.1f | %6.2fx | %7.2fx |\n", name.c_str(), us, baseline_us / us,
                    one / us);
        std::fflush(stdout);
      }
    }
    std::printf(
        "\nus/row = wall time of run_study / rows (per row, not per core); ratio = plain loop\n"
        "us/run / us/row; scaling = 1-thread time / this time.\n");
    fs::remove_all(dir);
  }

  if (method_table) {
    // us/run of integrate_run, early stop on, per method and tolerance (the table of
    // docs/PERFORMANCE.md that run/steppers.hpp's auto_method follows).
    const std::vector<double> rtols = {1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 1e-10, 1e-12, 1e-13};
    std::printf("\nus/run (RHS/run) per adaptive method and rtol, atol = rtol/100, early stop\n");
    std::printf("| %-12s |", "method");
    for (double rt : rtols) std::printf(" %15.0e |", rt);
    std::printf("\n| --- |");
    for (std::size_t i = 0; i < rtols.size(); ++i) std::printf(" ---: |");
    std::printf("\n");
    for (const auto& k : basin::keywords<basin::Method>()) {
      if (basin::is_fixed_step(k.value) || !basin::is_stepper(k.value)) continue;
      std::printf("| %-12s |", k.name);
      for (double rt : rtols) {
        const Variant v{"", [&base, &k, rt](const State& x0) {
                          basin::RunInput in = base;
                          in.x0 = x0;
                          in.integrator.method = k.value;
                          in.integrator.rtol = rt;
                          in.integrator.atol = rt / 100.0;
                          const basin::RunResult r = basin::integrate_run(in);
                          return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
                        }};
        const Measured m = measure(v, xs, repeat);
        std::printf(" %7.1f (%5.0f) |", m.us_per_run, m.rhs);
        std::fflush(stdout);
      }
      std::printf("\n");
    }
  }

  if (sampled_runs > 0) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 1);
    const std::vector<State> few(xs.begin(),
                                 xs.begin() + std::min<std::ptrdiff_t>(sampled_runs, runs));
    std::printf(
        "\nsampled-data control (zero-order hold, no delay), rkf78, full horizon, %zu runs\n",
        few.size());
    std::printf("%-28s %10s %10s %10s %9s %12s  %s\n", "period", "us/run", "steps/run", "RHS/run",
                "cost", "us/sample", "outcomes");
    double continuous_us = 0.0;
    for (const double period : {0.0, 1.0, 0.3, 0.1, 0.03, 0.01}) {
      const Variant v{
          "", [&base, period](const State& x0) {
            basin::RunInput in = base;
            in.x0 = x0;
            in.integrator.method = basin::Method::rkf78;
            in.convergence.stop_on_certificate = in.convergence.stop_on_dwell = false;
            if (period > 0.0)
              in.perturbations.items.push_back(
                  std::make_shared<basin::SampledControlTiming>(basin::ControlTiming{period, 0.0}));
            const basin::RunResult r = basin::integrate_run(in);
            return RunStats{r.n_steps, r.n_rhs, static_cast<int>(r.outcome)};
          }};
      const Measured m = measure(v, few, repeat);
      if (period == 0.0) continuous_us = m.us_per_run;
      const std::string outcomes = outcome_list(m);
      const std::string label = period == 0.0 ? "continuous" : std::to_string(period) + " s";
      std::printf("%-28s %10.1f %10.1f %10.1f %8.2fx %12.3f  %s\n", label.c_str(), m.us_per_run,
                  m.steps, m.rhs, m.us_per_run / continuous_us,
                  period > 0.0 ? m.us_per_run / (kTFinal / period) : 0.0, outcomes.c_str());
      std::fflush(stdout);
    }
    std::printf(
        "\ncost = us/run relative to continuous control; us/sample = us/run divided by the\n"
        "number of control samples over the horizon.\n");
  }
  return 0;
}
