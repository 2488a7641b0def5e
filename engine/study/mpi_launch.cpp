#include <cstdlib>
#include <string>

#include "study/mpi_runner.hpp"

namespace basin {

namespace {
long env_long(const char* name) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return -1;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return (end != nullptr && *end == '\0' && n > 0) ? n : -1;
}
// A rank: 0 or more, -1 when unset or not a number.
long env_rank(const char* name) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return -1;
  char* end = nullptr;
  const long n = std::strtol(v, &end, 10);
  return (end != nullptr && *end == '\0' && n >= 0) ? n : -1;
}

long launch_rank() {
  for (const char* rank_var : {"OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", "SLURM_PROCID"}) {
    const long r = env_rank(rank_var);
    if (r >= 0) return r;
  }
  return -1;
}
}  // namespace

MpiLaunch detect_mpi_launch() {
  MpiLaunch l;
  for (const char* size_var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"}) {
    if (std::getenv(size_var) != nullptr) {
      l.launched = true;
      l.size = env_long(size_var);
      l.rank = launch_rank();
      return l;
    }
  }
  if (std::getenv("PMIX_RANK") != nullptr) {
    l.launched = true;
    l.size = env_long("SLURM_STEP_NUM_TASKS");
    l.rank = launch_rank();
  }
  return l;
}

}  // namespace basin
