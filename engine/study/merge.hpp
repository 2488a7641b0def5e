// `basin merge`: joins the part files of a sharded study (`basin run --shard K/N`) into the
// results file the unsharded run writes (docs/CLUSTER.md). The parts must belong to one study
// (config text, seed, engine version, samples per sweep value) and hold every row exactly once;
// the merged records go through a journal and the same table and file code as run_study, so
// /samples is byte-identical to a single-process run and the tables are recomputed.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace basin {

struct MergeOptions {
  std::string output;
  bool overwrite = false;
  bool quiet = false;
  // Set from a signal handler: the merge stops between blocks of rows, writes nothing and
  // throws Interrupted (io/output_file.hpp).
  const std::atomic<bool>* stop = nullptr;
};

struct MergeReport {
  std::string output;
  std::uint64_t rows = 0;
  std::size_t parts = 0;
  double seconds = 0.0;
};

// Throws ConfigError (exit 2) for parts that do not exist, are an unfinished shard's journal
// (`.partial`) or not part files, belong to different studies
// or another basin version, or do not cover the rows exactly once (the message names the
// missing or duplicated rows and, for missing ones, the commands that fill them); and for an
// output that is one of the parts, exists without `overwrite`, is locked or is no regular file
// (io/output_file.hpp). std::runtime_error (exit 3) for unreadable files, I/O errors and a part
// whose records fail their digests (/part/record_digest: the file was edited or damaged).
MergeReport merge_parts(const std::vector<std::string>& parts, const MergeOptions& opt);

}  // namespace basin
