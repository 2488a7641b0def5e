#include "study/merge.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <set>
#include <system_error>

#include "io/config_reader.hpp"
#include "io/journal.hpp"
#include "io/results_file.hpp"
#include "study/runner.hpp"
#include "study/sample.hpp"
#include "study/shard.hpp"

namespace basin {

namespace fs = std::filesystem;

namespace {

struct Part {
  std::string path;
  std::string config, config_path, engine_version, shard;
  std::string cases_file, cases_sha256;  // a study with a case table: where and which
  std::uint64_t seed = 0, samples = 0, study_rows = 0, shard_k = 0, shard_n = 0, rows = 0;
  std::vector<RowRange> blocks;
  std::vector<std::uint64_t> starts;  // part row of each block's first row
};

// A block of global rows and where it is stored.
struct Piece {
  RowRange rows;
  std::size_t part;
  std::uint64_t part_row;  // part row of rows.begin
};

std::uint64_t attr_u64(const ResultsReader& r, const char* name) {
  const std::int64_t v = r.attr_int("/part", name);
  if (v < 0) throw std::runtime_error(fmt::format("{}: /part {} is negative", r.path(), name));
  return static_cast<std::uint64_t>(v);
}

// Refuses, as bad input (exit 2), a part that is missing or is the journal of a shard that did
// not finish: the messages say what to run.
void check_part_file(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st))
    throw ConfigError(fmt::format(
        "{}: no such part file; give the part files `basin run --shard K/N` wrote", path));
  if (fs::is_directory(st))
    throw ConfigError(fmt::format("{}: is a directory, not a part file", path));
  char magic[8] = {};
  std::FILE* f = std::fopen(path.c_str(), "rb");
  const bool journal = f != nullptr && std::fread(magic, 1, sizeof magic, f) == sizeof magic &&
                       std::memcmp(magic, "BASINJNL", sizeof magic) == 0;
  if (f != nullptr) std::fclose(f);
  if (journal)
    throw ConfigError(fmt::format(
        "{}: is the journal of a shard that has not finished (a .partial file), not a part; "
        "finish the shard with the command that started it and --resume (basin run STUDY "
        "--shard K/N -o PART.h5 --resume), then merge its part file",
        path));
}

Part read_part(const std::string& path) {
  check_part_file(path);
  Part p;
  p.path = path;
  // Opened to check it and closed again: the merge opens one part at a time, so the number of
  // parts is not bounded by the open-file limit.
  const ResultsReader r(path);
  if (!r.complete())
    throw ConfigError(
        fmt::format("{}: the file is incomplete (complete = 0); run its shard "
                    "again",
                    path));
  if (!r.exists("/part"))
    throw ConfigError(fmt::format(
        "{}: not a part file (it has no /part group); `basin merge` joins the files written by "
        "`basin run --shard K/N`",
        path));
  p.config = r.attr_string("/", "config");
  p.engine_version = r.attr_string("/", "engine_version");
  p.seed = static_cast<std::uint64_t>(r.attr_int("/", "seed"));
  p.rows = r.n_rows();
  p.shard = r.attr_string("/part", "shard");
  p.config_path = r.attr_string("/part", "config_path");
  if (r.has_attr("/", "cases_sha256")) {
    p.cases_file = r.attr_string("/", "cases_file");
    p.cases_sha256 = r.attr_string("/", "cases_sha256");
  }
  p.samples = attr_u64(r, "samples_per_sweep");
  p.study_rows = attr_u64(r, "study_rows");
  p.shard_k = attr_u64(r, "shard_k");
  p.shard_n = attr_u64(r, "shard_n");
  const std::vector<std::int64_t> b = r.read_i64("/part/row_begin");
  const std::vector<std::int64_t> e = r.read_i64("/part/row_end");
  if (b.size() != e.size())
    throw std::runtime_error(fmt::format("{}: /part/row_begin and row_end differ in length", path));
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (b[i] < 0 || e[i] < b[i] || static_cast<std::uint64_t>(e[i]) > p.study_rows)
      throw std::runtime_error(
          fmt::format("{}: /part block {} [{}, {}) is not a row range of the study's {} rows", path,
                      i, b[i], e[i], p.study_rows));
    p.starts.push_back(n);
    p.blocks.push_back({static_cast<std::uint64_t>(b[i]), static_cast<std::uint64_t>(e[i])});
    n += p.blocks.back().size();
  }
  if (n != p.rows)
    throw std::runtime_error(fmt::format(
        "{}: /part lists {} rows but /samples holds {}; the file is damaged", path, n, p.rows));
  if (!r.exists("/part/record_digest"))
    throw ConfigError(fmt::format(
        "{}: has no /part/record_digest, the digests basin merge checks its records with (a "
        "part written before them); run its shard again with this basin",
        path));
  return p;
}

std::string rows_text(const RowRange& r) {
  return r.size() == 1 ? fmt::format("row {}", r.begin)
                       : fmt::format("rows {}..{}", r.begin, r.end - 1);
}

// The name of shard k's part by the first part's naming: its shard number in the file name
// replaced by k (part_1.h5 → part_7.h5), else <dir>/<study>.part-K-of-N.h5.
std::string part_name_for(const Part& like, std::uint64_t k, const std::string& study) {
  const fs::path p(like.path);
  std::string name = p.filename().string();
  const std::string own = std::to_string(like.shard_k);
  for (std::size_t at = name.rfind(own); at != std::string::npos;
       at = at ? name.rfind(own, at - 1) : std::string::npos) {
    const bool left = at == 0 || !std::isdigit(static_cast<unsigned char>(name[at - 1]));
    const std::size_t after = at + own.size();
    const bool right =
        after >= name.size() || !std::isdigit(static_cast<unsigned char>(name[after]));
    if (left && right) {
      name.replace(at, own.size(), std::to_string(k));
      return (p.parent_path() / name).string();
    }
    if (at == 0) break;
  }
  return (p.parent_path() / fmt::format("{}.part-{}-of-{}.h5", study, k, like.shard_n)).string();
}

// Where config text `a` first differs from `b`: its line there, quoted and cut to 60
// characters, e.g. `line 3: "seed = 7"`, or that it ends there.
std::string first_difference(const std::string& a, const std::string& b) {
  std::size_t line = 1, start = 0;
  for (std::size_t i = 0; i < a.size() && i < b.size() && a[i] == b[i]; ++i) {
    if (a[i] == '\n') {
      ++line;
      start = i + 1;
    }
  }
  if (start >= a.size()) return fmt::format("line {}: (the text ends)", line);
  std::string text = a.substr(start, a.find('\n', start) - start);
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return fmt::format("line {}: \"{}\"", line, text);
}

void check_same_study(const Part& a, const Part& b) {
  const auto differ = [&](const char* what, const std::string& va, const std::string& vb) {
    throw ConfigError(fmt::format(
        "{} and {} are parts of different studies: their {} differ ({} vs {}); merge only the "
        "parts of one study, run with the same config, seed, --samples and basin version",
        a.path, b.path, what, va, vb));
  };
  if (a.config != b.config)
    differ("config texts", first_difference(a.config, b.config),
           first_difference(b.config, a.config));
  if (a.seed != b.seed) differ("seeds", std::to_string(a.seed), std::to_string(b.seed));
  if (a.samples != b.samples)
    differ("samples per sweep value (--samples)", std::to_string(a.samples),
           std::to_string(b.samples));
  if (a.engine_version != b.engine_version)
    differ("engine versions", a.engine_version, b.engine_version);
  if (a.study_rows != b.study_rows)
    differ("study row counts", std::to_string(a.study_rows), std::to_string(b.study_rows));
}

// The parts, read and checked to be parts of one study, written by this basin.
std::vector<Part> read_parts(const std::vector<std::string>& paths) {
  std::vector<Part> parts;
  parts.reserve(paths.size());
  for (const std::string& p : paths) {
    parts.push_back(read_part(p));
    if (parts.size() > 1) check_same_study(parts.front(), parts.back());
  }
  const Part& ref = parts.front();
  if (ref.engine_version != BASIN_VERSION)
    throw ConfigError(fmt::format(
        "{}: written by basin {}, this is basin {}; merge with the version that ran the shards",
        ref.path, ref.engine_version, BASIN_VERSION));
  return parts;
}

// The parts' non-empty blocks, sorted by their first row.
std::vector<Piece> pieces_in_row_order(const std::vector<Part>& parts) {
  std::vector<Piece> pieces;
  for (std::size_t i = 0; i < parts.size(); ++i)
    for (std::size_t b = 0; b < parts[i].blocks.size(); ++b)
      if (parts[i].blocks[b].size()) pieces.push_back({parts[i].blocks[b], i, parts[i].starts[b]});
  std::sort(pieces.begin(), pieces.end(),
            [](const Piece& x, const Piece& y) { return x.rows.begin < y.rows.begin; });
  return pieces;
}

// The rows of the study no part holds, and those more than one part holds.
struct Coverage {
  std::vector<RowRange> missing;
  std::vector<std::string> duplicated;  // one line per overlap, naming both parts
};

// Walks the pieces in row order: every row must be in exactly one.
Coverage coverage_of(const std::vector<Part>& parts, const std::vector<Piece>& pieces,
                     std::uint64_t rows_total) {
  Coverage c;
  std::uint64_t cursor = 0;
  std::size_t last = 0;  // the part that covers the rows up to cursor
  for (const Piece& p : pieces) {
    if (p.rows.begin > cursor) c.missing.push_back({cursor, p.rows.begin});
    if (p.rows.begin < cursor)
      c.duplicated.push_back(fmt::format("{} are in both {} (shard {}) and {} (shard {})",
                                         rows_text({p.rows.begin, std::min(cursor, p.rows.end)}),
                                         parts[last].path, parts[last].shard, parts[p.part].path,
                                         parts[p.part].shard));
    if (p.rows.end > cursor) {
      cursor = p.rows.end;
      last = p.part;
    }
  }
  if (cursor < rows_total) c.missing.push_back({cursor, rows_total});
  return c;
}

constexpr std::size_t kListed = 10;  // the longest list a refusal prints

// Refuses parts that hold some rows more than once, listing the overlaps.
void refuse_overlaps(const std::vector<std::string>& duplicated) {
  std::string msg =
      fmt::format("the parts hold some rows more than once ({} overlaps):", duplicated.size());
  for (std::size_t i = 0; i < std::min(kListed, duplicated.size()); ++i)
    msg += "\n  " + duplicated[i];
  if (duplicated.size() > kListed)
    msg += fmt::format("\n  ... and {} more", duplicated.size() - kListed);
  msg += "\ngive each shard's part once";
  throw ConfigError(msg);
}

// The shards of N that hold the missing rows, by the shard rule.
std::set<std::uint64_t> shards_holding(const std::vector<RowRange>& missing, std::uint64_t shard_n,
                                       std::uint64_t samples) {
  std::set<std::uint64_t> shards;
  for (const RowRange& m : missing) {
    for (std::uint64_t s = m.begin / samples; s * samples < m.end; ++s) {
      const std::uint64_t lo = std::max(m.begin, s * samples) - s * samples;
      const std::uint64_t hi = std::min(m.end, (s + 1) * samples) - s * samples;
      const std::uint64_t k0 = shard_of_sample(lo, shard_n, samples);
      const std::uint64_t k1 = shard_of_sample(hi - 1, shard_n, samples);
      for (std::uint64_t k = k0; k <= k1; ++k) shards.insert(k);
    }
  }
  return shards;
}

// Refuses parts that miss rows: how many and which, the shards of N (the first part's) that
// hold them, and the commands that run those shards (with --samples when it is not the
// config's own `default_samples`).
void refuse_missing_rows(const std::vector<RowRange>& missing, const Part& ref,
                         const StudyConfig& cfg, std::uint64_t rows_total,
                         std::uint64_t default_samples) {
  std::uint64_t n_missing = 0;
  for (const RowRange& m : missing) n_missing += m.size();
  const std::set<std::uint64_t> shards = shards_holding(missing, ref.shard_n, cfg.samples);
  std::string msg = fmt::format("the parts miss {} of the study's {} rows:", n_missing, rows_total);
  for (std::size_t i = 0; i < std::min(kListed, missing.size()); ++i)
    msg += "\n  " + rows_text(missing[i]);
  if (missing.size() > kListed)
    msg += fmt::format("\n  ... and {} more ranges", missing.size() - kListed);
  msg +=
      fmt::format("\nthey belong to {} shard{} of {}; run {} and merge again:", shards.size(),
                  shards.size() == 1 ? "" : "s", ref.shard_n, shards.size() == 1 ? "it" : "them");
  const std::string samples_flag =
      cfg.samples != default_samples ? fmt::format(" --samples {}", cfg.samples) : "";
  std::size_t listed = 0;
  for (std::uint64_t k : shards) {
    if (listed++ == kListed) {
      msg += fmt::format("\n  ... and {} more shards", shards.size() - kListed);
      break;
    }
    msg += fmt::format("\n  basin run {} --shard {}/{}{} -o {}", ref.config_path, k, ref.shard_n,
                       samples_flag, part_name_for(ref, k, cfg.name));
  }
  throw ConfigError(msg);
}

// Claims the merged results file, which may be none of the parts.
OutputFile claim_merged_output(const std::vector<std::string>& paths, const MergeOptions& opt) {
  OutputRules rules;
  rules.what = "merged results file";
  rules.option = "OUT.h5 (the first argument)";
  rules.overwrite = opt.overwrite;
  rules.inputs = paths;
  rules.beside = {".merging"};
  rules.stop = opt.stop;
  return OutputFile::claim(opt.output, rules);
}

// Refuses the n records `recs` that part reader `r` holds from part row `part_row` on, for
// study rows `g` on, unless each matches the digest its shard stored for it at its study row
// (a part edited after it was written, an outcome changed or rows swapped, is refused) and is
// the sample of that row.
void check_part_records(const ResultsReader& r, std::uint64_t part_row, std::uint64_t g,
                        std::size_t n, const RunRecord* recs, const RecordKey& key,
                        const std::vector<SampleField>& digested, std::uint64_t samples) {
  const std::vector<std::uint64_t> digests = r.read_rows_u64("/part/record_digest", part_row, n);
  for (std::size_t i = 0; i < n; ++i) {
    const RunRecord& rec = recs[i];
    if (digests[i] != stored_record_digest(key, g + i, rec, digested))
      throw std::runtime_error(fmt::format(
          "{}: part row {} (study row {}) does not match its record digest: the file was "
          "edited or damaged after its shard wrote it; run that shard again",
          r.path(), part_row + i, g + i));
    if (rec.index != index_of_row(g + i, samples) ||
        static_cast<std::size_t>(rec.sweep_index) != sweep_of_row(g + i, samples))
      throw std::runtime_error(
          fmt::format("{}: part row {} holds sample {} of sweep row {}, but its /part blocks place "
                      "it at study row {}; the file is damaged",
                      r.path(), part_row + i, rec.index, rec.sweep_index, g + i));
  }
}

// Appends the pieces' records to `journal` in row order, in blocks, each record checked
// (check_part_records); the parts are opened one at a time.
void copy_records_in_row_order(ResultsJournal& journal, const std::vector<Part>& parts,
                               const std::vector<Piece>& pieces, const StudyPlan& plan,
                               const MergeOptions& opt) {
  const ResultsMeta& meta = plan.meta;
  const std::vector<SampleField>& pert = meta.perturbation_fields;
  const std::vector<SampleField> digested =
      stored_sample_fields(meta.gyrostat, meta.sweep, meta.target, pert);
  const RecordKey key = record_key(parts.front().config, parts.front().seed);
  std::vector<RunRecord> buf(kWriteBlockRows);
  std::optional<ResultsReader> open;  // the part being read
  std::size_t open_part = parts.size();
  for (const Piece& p : pieces) {
    if (p.part != open_part) {
      open.reset();
      open.emplace(parts[p.part].path);
      open_part = p.part;
    }
    const ResultsReader& r = *open;
    for (std::uint64_t g = p.rows.begin; g < p.rows.end; g += buf.size()) {
      const std::size_t n =
          static_cast<std::size_t>(std::min<std::uint64_t>(buf.size(), p.rows.end - g));
      const std::uint64_t part_row = p.part_row + (g - p.rows.begin);
      r.read_records(part_row, n, buf.data(), pert);
      check_part_records(r, part_row, g, n, buf.data(), key, digested, plan.config.samples);
      journal.append(buf.data(), n);
      if (opt.stop != nullptr && opt.stop->load()) throw Interrupted(opt.output + ": not written");
    }
  }
}

}  // namespace

MergeReport merge_parts(const std::vector<std::string>& paths, const MergeOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  if (paths.empty()) throw ConfigError("basin merge: no part files given");
  const std::vector<Part> parts = read_parts(paths);
  const Part& ref = parts.front();

  StudyConfig study = parse_study_config(ref.config, ref.config_path);
  // A study with a case table: the table every part ran with, from where the parts read it.
  for (const Part& p : parts)
    if (p.cases_sha256 != ref.cases_sha256)
      throw ConfigError(fmt::format(
          "{}: ran with the case table of sha256 {}, but {} with {}; the parts are of different "
          "tables: run every shard with one table",
          p.path, p.cases_sha256.empty() ? "(none)" : p.cases_sha256, ref.path,
          ref.cases_sha256.empty() ? "(none)" : ref.cases_sha256));
  if (!study.cases_file.empty()) load_case_table(study, ref.cases_file, ref.cases_sha256);
  const std::uint64_t default_samples = study.samples;
  PlanRequest req;
  req.output = opt.output;
  req.samples = ref.samples;
  const StudyPlan plan = plan_study(study, req);
  const StudyConfig& cfg = plan.config;
  const std::uint64_t rows_total = plan.study_rows();
  if (rows_total != ref.study_rows)
    throw std::runtime_error(fmt::format("{}: /part says the study has {} rows, its config {}",
                                         ref.path, ref.study_rows, rows_total));

  // Every row exactly once.
  const std::vector<Piece> pieces = pieces_in_row_order(parts);
  const Coverage coverage = coverage_of(parts, pieces, rows_total);
  if (!coverage.duplicated.empty()) refuse_overlaps(coverage.duplicated);
  if (!coverage.missing.empty())
    refuse_missing_rows(coverage.missing, ref, cfg, rows_total, default_samples);

  MergeReport rep;
  rep.output = opt.output;
  rep.rows = rows_total;
  rep.parts = parts.size();
  OutputFile output = claim_merged_output(paths, opt);

  // The records in row order into a journal, the single-process runner's input to the tables
  // and the results file.
  const std::string scratch = opt.output + ".merging";
  std::error_code ec;
  fs::remove(scratch, ec);  // left by a merge that was killed; the lock is ours
  JournalHeader h;
  h.config_text = cfg.source_text;
  h.seed = cfg.seed;
  h.rows_total = rows_total;
  h.engine_version = BASIN_VERSION;
  try {
    ResultsJournal journal = ResultsJournal::create(scratch, h);
    copy_records_in_row_order(journal, parts, pieces, plan, opt);
    if (!write_study_results(plan, journal, output, opt.quiet, opt.stop))
      throw Interrupted(opt.output + ": not written");
  } catch (...) {
    fs::remove(scratch, ec);
    throw;
  }
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace basin
