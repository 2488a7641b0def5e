// Runs integrated in SIMD lanes: W runs advance together, one attempted step per lane per call
// of the kernel (run/lane_kernel.hpp), each lane with its own state, step size, accept/reject,
// constants and tolerances; a lane whose run ends takes the next run at once. The kernel is
// compiled for AVX-512 (8 lanes), AVX2 with FMA3 (4) and one lane (with and without FMA) and
// chosen at run time for the CPU, so one binary runs on any x86-64. A run's arithmetic never
// depends on its neighbours, so its result is the same bit for bit in any lane, at any width, and
// alone (integrate_run).
//
// Which runs: the seed's ideal loop (no perturbation) of a rigid plant on a circular orbit
// (no wheels, e = 0), law (1.4) or (1.21), with method dopri5 or dop853 (`auto`'s choice for
// tolerances up to 1e-3): the hot path of most studies. Every other run goes through the
// scalar odeint loop of run/run.cpp. docs/PERFORMANCE.md measures both.
#pragma once

#include <optional>
#include <span>
#include <string>

#include "run/lane_arch.hpp"
#include "run/run.hpp"

namespace basin {

// True when integrate_run integrates `in` with the lane kernels (above).
bool runs_in_lanes(const RunInput& in);

// results[i] = integrate_run(runs[i]) for every i (bit for bit), the runs that run in lanes
// `width` at a time (0: the widest unit of this CPU with fused multiply-add, or the narrower
// one BASIN_SIMD names: scalar, avx2, avx512; a width this CPU lacks falls back to a narrower). A
// run whose `stop` flag is set when its turn comes is not started (interrupted).
// RunResult::wall_seconds is the run's share of the batch's wall time. kBaselineLane as `width`:
// one lane with the baseline unit's arithmetic (libm's fma), what a CPU without FMA runs, and
// every attempt through the driver (no quiet steps, lane_kernel.hpp); for the tests, which check
// that it gives the same bits.
inline constexpr int kBaselineLane = -1;
void integrate_runs(std::span<const RunInput> runs, std::span<RunResult> results, int width = 0);

// The width integrate_runs uses by default, and its instruction set's name.
int lane_width();
std::string lane_isa();

namespace run_detail {
// integrate_run of a run that runs in lanes: the kernel for one lane (scalar arithmetic);
// nothing for a run that does not.
std::optional<RunResult> integrate_in_lane(const RunInput& in, const StepObserver& observer);

// For the benchmark's operation count (bench/bench_flops.cpp): integrate_runs in one lane with
// the one-lane kernel `pick` gives for each kind (an instrumented one); false, and the runs left
// alone, when one runs outside the lanes or `pick` has no kernel for its kind.
using LaneKernelPick = lanes::StepFn<1> (*)(const lanes::Kind&);
bool integrate_runs_with(std::span<const RunInput> runs, std::span<RunResult> results,
                         LaneKernelPick pick);
// While on, the lanes count the time-stamp-counter ticks spent in their kernel calls.
void time_lane_kernels(bool on);
std::uint64_t lane_kernel_ticks();
}  // namespace run_detail

}  // namespace basin
