// One study over the ranks of an MPI job (docs/CLUSTER.md): `mpirun -n P basin run STUDY.toml`.
// Rank 0 reads the config and broadcasts its text, holds the output's lock and the journal,
// and hands out ranges of rows on demand (dynamic load balancing: runs differ in cost by
// orders of magnitude); every rank, rank 0 included, runs its ranges on its TBB pool with
// run_range and sends the records back; rank 0 journals them strictly in row order, so the
// journal, --resume and the results file are those of the single-process runner, and one
// process (rank 0) writes the HDF5 file with the serial HDF5 library.
//
// detect_mpi_launch is in every build; run_study_mpi only where CMake found MPI
// (BASIN_HAVE_MPI, option BASIN_MPI): engine/study/mpi_runner.cpp.
#pragma once

#include <string>

#include "study/runner.hpp"

namespace basin {

// Whether an MPI launcher (mpirun, mpiexec, srun) started this process, from the variables it
// sets: OMPI_COMM_WORLD_SIZE (Open MPI), PMI_SIZE (MPICH, Slurm PMI-2), PMIX_RANK (PMIx, with
// the size from SLURM_STEP_NUM_TASKS when Slurm set it). A plain `basin run` has none of them
// and never initialises MPI.
struct MpiLaunch {
  bool launched = false;
  long size = -1;  // processes started; -1 when the launcher does not say
  long rank = -1;  // this process's rank (0, 1, ...); -1 when the launcher does not say
};
MpiLaunch detect_mpi_launch();

// True when this build can run a study over MPI ranks.
constexpr bool mpi_built() {
#if BASIN_HAVE_MPI
  return true;
#else
  return false;
#endif
}

#if BASIN_HAVE_MPI
struct MpiRunResult {
  bool root = false;  // rank 0: `report` is the job's; other ranks return with root = false
  RunnerReport report;
  int ranks = 1;
};

// Initialises MPI (MPI_THREAD_FUNNELED), runs the study of `study_path` over every rank of
// MPI_COMM_WORLD and finalises MPI. On rank 0 it throws what run_study throws for errors found
// before any work (the other ranks then return quietly); an error after the work has started
// is reported on stderr and ends the job with MPI_Abort (exit 2 for bad input, 3 otherwise).
MpiRunResult run_study_mpi(const std::string& study_path, const RunnerOptions& opt);
#endif

}  // namespace basin
