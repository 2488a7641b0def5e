// When basin starts MPI (engine/study/mpi_runner.hpp, docs/CLUSTER.md): only when an MPI
// launcher's variables are present, so that a plain `basin run` never initialises MPI, and a
// launcher that started a single process (an srun task of a job array) runs it as one process.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <string>
#include <vector>

#include "study/mpi_runner.hpp"

using basin::detect_mpi_launch;

namespace {

const std::vector<std::string> kVars = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK",
                                        "SLURM_STEP_NUM_TASKS"};

// Clears the launcher variables for the test and restores them after it.
struct CleanEnv {
  std::vector<std::pair<std::string, std::string>> saved;
  CleanEnv() {
    for (const std::string& v : kVars) {
      if (const char* x = std::getenv(v.c_str())) saved.emplace_back(v, x);
      ::unsetenv(v.c_str());
    }
  }
  ~CleanEnv() {
    for (const std::string& v : kVars) ::unsetenv(v.c_str());
    for (const auto& [k, x] : saved) ::setenv(k.c_str(), x.c_str(), 1);
  }
};

}  // namespace

TEST_CASE("a plain start is not an MPI launch", "[mpi]") {
  const CleanEnv env;
  CHECK_FALSE(detect_mpi_launch().launched);
}

TEST_CASE("Open MPI, PMI and PMIx launches are seen with their size", "[mpi]") {
  const CleanEnv env;
  ::setenv("OMPI_COMM_WORLD_SIZE", "4", 1);
  CHECK(detect_mpi_launch().launched);
  CHECK(detect_mpi_launch().size == 4);
  ::unsetenv("OMPI_COMM_WORLD_SIZE");

  ::setenv("PMI_SIZE", "1", 1);  // one srun task: run as a single process, no MPI
  CHECK(detect_mpi_launch().launched);
  CHECK(detect_mpi_launch().size == 1);
  ::unsetenv("PMI_SIZE");

  ::setenv("PMIX_RANK", "0", 1);
  CHECK(detect_mpi_launch().launched);
  CHECK(detect_mpi_launch().size == -1);  // the launcher does not say
  ::setenv("SLURM_STEP_NUM_TASKS", "16", 1);
  CHECK(detect_mpi_launch().size == 16);
}
