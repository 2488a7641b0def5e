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
}  // namespace

MpiLaunch detect_mpi_launch() {
  MpiLaunch l;
  for (const char* size_var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"}) {
    if (std::getenv(size_var) != nullptr) {
      l.launched = true;
      l.size = env_long(size_var);
      return l;
    }
  }
  if (std::getenv("PMIX_RANK") != nullptr) {
    l.launched = true;
    l.size = env_long("SLURM_STEP_NUM_TASKS");
  }
  return l;
}

}  // namespace basin
