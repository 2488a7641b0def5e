// `basin merge OUT.h5 PART.h5...`: the part files of `basin run --shard K/N` into the results
// file of the whole study (docs/CLUSTER.md).
#include <fmt/core.h>

#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/inspect.hpp"
#include "cli/options.hpp"
#include "cli/signals.hpp"
#include "study/merge.hpp"
#include "study/mpi_runner.hpp"

namespace basin::cli {

void add_merge_command(CLI::App& app, int& exit_code) {
  struct Args {
    std::string output;
    std::vector<std::string> parts;
    bool overwrite = false, quiet = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Join the part files of `basin run --shard K/N` into the results file the unsharded run "
      "writes (tables recomputed). Exit 2 if the parts are of different studies or miss or "
      "repeat rows; the message names the rows and the commands that fill them.");
  cmd->add_option("output", args->output, "merged results file")->required()->check(not_empty());
  cmd->add_option("parts", args->parts, "part files (part_*.h5)")->required();
  cmd->add_flag("--overwrite", args->overwrite, "replace an existing results file");
  add_quiet_flag(cmd, args->quiet);
  cmd->callback([args, &exit_code] {
    // Under an MPI launcher (`mpirun -n 2 basin merge`, or `srun` in a job of several tasks)
    // every process runs this command: rank 0 merges, the others have nothing to do.
    const MpiLaunch launch = detect_mpi_launch();
    if (launch.launched && launch.rank > 0) {
      exit_code = 0;
      return;
    }
    stop_on_signals();
    MergeOptions opt;
    opt.output = args->output;
    opt.overwrite = args->overwrite;
    opt.quiet = args->quiet;
    opt.stop = &stop_flag();
    const MergeReport rep = merge_parts(args->parts, opt);
    if (!args->quiet)
      fmt::print(stderr, "basin: merged {} parts, {} runs, in {:.2f} s → {}\n", rep.parts, rep.rows,
                 rep.seconds, rep.output);
    print_inspect(rep.output, false, /*metrics=*/false);
    exit_code = 0;
  });
}

}  // namespace basin::cli
