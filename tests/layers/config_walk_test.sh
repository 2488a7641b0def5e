#!/usr/bin/env bash
# The walk of a study config (scripts/config_walk.py): from basin::run_study(const StudyConfig&,
# const RunnerOptions&), every call that passes the config on, each function expanded once. A
# stay is a move into a function of another file, a climb a return from a lower layer to a
# higher one. This test
#   1. checks the counting rules on the script's planted call graph (--self-test);
#   2. plants a small engine of four layers (model < perturb < io < study) whose walk is worked
#      out by hand below, and requires exactly those counts: a StudyPlan carrying the config, a
#      member function of the plan (implicit object), a virtual call (both overrides), a
#      RowExecutor passed down (the function bound to the parameter), lambdas stored into a
#      std::function member of the schema, calls that pass no config (not moves), a function
#      called again (a move, not expanded again), and a call through a local variable
#      (unresolved); the same counts when every source is parsed (the search for the sources
#      the walk needs misses none); the limits exit 1 and name the limit;
#   3. measures the engine: fails when its walk has more than 8 climbs or 30 stays.
# Exit 77 (skipped) when Debian's python has no libclang bindings (apt package python3-clang-14).
#
# Usage (ctest passes both): config_walk_test.sh BASIN_EXE SCRATCH_DIR
set -u
source "$(dirname "$0")/../support/harness.sh"
src="${BASIN_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}"
enter_scratch "$2"
SCRATCH="$PWD"
py=/usr/bin/python3
walk="$src/scripts/config_walk.py"

if ! "$py" -c 'import clang.cindex as c; c.Config.set_library_file("/usr/lib/llvm-14/lib/libclang.so.1"); c.Index.create()' 2>/dev/null; then
  echo "skipped: $py cannot use clang.cindex (apt-get install python3-clang-14)"
  exit 77
fi

# ---- 1. The counting rules on a synthetic call graph ------------------------------------------
"$py" "$walk" --self-test >selftest.txt 2>&1
check "self-test: the counting rules on the planted call graph" test $? -eq 0
grep -q "^self-test: ok" selftest.txt || cat selftest.txt

# ---- 2. A planted engine -----------------------------------------------------------------------
tree="$SCRATCH/planted"
mkdir -p "$tree"/engine/{model,perturb,io,study}
cat >"$tree/CMakeLists.txt" <<'EOF'
basin_layer(model)
basin_layer(perturb DEPS model)
basin_layer(io DEPS perturb)
basin_layer(study DEPS io perturb)
EOF
cat >"$tree/engine/model/config.hpp" <<'EOF'
#pragma once
#include <string>
namespace basin {
struct StudyConfig {
  int seed = 0;
  std::string name;
  bool has(const std::string& key) const;
};
inline int seed_of(const StudyConfig& c) { return c.seed; }
int unrelated(int x);
}  // namespace basin
EOF
cat >"$tree/engine/model/config.cpp" <<'EOF'
#include "model/config.hpp"
namespace basin {
bool StudyConfig::has(const std::string& key) const { return key == name; }
int unrelated(int x) { return x + 1; }
}  // namespace basin
EOF
cat >"$tree/engine/perturb/kind.hpp" <<'EOF'
#pragma once
#include "model/config.hpp"
namespace basin {
struct Kind {
  virtual ~Kind() = default;
  virtual double make(const StudyConfig& cfg) const = 0;
  bool active(const StudyConfig& cfg) const { return cfg.has("x"); }
};
const Kind& kind_a();
const Kind& kind_b();
double make_all(const StudyConfig& cfg);
}  // namespace basin
EOF
cat >"$tree/engine/perturb/a.cpp" <<'EOF'
#include "perturb/kind.hpp"
namespace basin {
namespace {
struct A : Kind {
  double make(const StudyConfig& cfg) const override { return seed_of(cfg); }
};
}  // namespace
const Kind& kind_a() {
  static const A a;
  return a;
}
}  // namespace basin
EOF
cat >"$tree/engine/perturb/b.cpp" <<'EOF'
#include "perturb/kind.hpp"
namespace basin {
namespace {
struct B : Kind {
  double make(const StudyConfig&) const override { return 1.0; }
};
}  // namespace
const Kind& kind_b() {
  static const B b;
  return b;
}
}  // namespace basin
EOF
cat >"$tree/engine/perturb/registry.cpp" <<'EOF'
#include "perturb/kind.hpp"
namespace basin {
double make_all(const StudyConfig& cfg) {
  double sum = unrelated(cfg.seed);  // passes an int: not a move
  for (const Kind* k : {&kind_a(), &kind_b()})
    if (k->active(cfg)) sum += k->make(cfg);
  return sum;
}
}  // namespace basin
EOF
cat >"$tree/engine/io/schema.hpp" <<'EOF'
#pragma once
#include <functional>
#include <string>
#include <vector>
#include "model/config.hpp"
namespace basin {
struct KeyDecl {
  std::string key;
  std::function<std::string(const StudyConfig&)> write;
};
const std::vector<KeyDecl>& schema();
std::string write_all(const StudyConfig& cfg);
}  // namespace basin
EOF
cat >"$tree/engine/io/schema.cpp" <<'EOF'
#include "io/schema.hpp"
namespace basin {
const std::vector<KeyDecl>& schema() {
  static const std::vector<KeyDecl> s = [] {
    std::vector<KeyDecl> v(2);
    v[0].key = "seed";
    v[0].write = [](const StudyConfig& c) { return std::to_string(seed_of(c)); };
    v[1].key = "name";
    v[1].write = [](const StudyConfig& c) { return c.name; };
    return v;
  }();
  return s;
}
}  // namespace basin
EOF
cat >"$tree/engine/io/writer.cpp" <<'EOF'
#include "io/schema.hpp"
namespace basin {
std::string write_all(const StudyConfig& cfg) {
  std::string out;
  for (const KeyDecl& d : schema()) out += d.write(cfg);
  const std::function<std::string(const StudyConfig&)> local = [](const StudyConfig& c) {
    return c.name;
  };
  return out + local(cfg);  // through a variable: unresolved
}
}  // namespace basin
EOF
cat >"$tree/engine/study/plan.hpp" <<'EOF'
#pragma once
#include "model/config.hpp"
namespace basin {
struct StudyPlan {
  StudyConfig config;
  StudyConfig row_config() const;
  int seed() const { return config.seed; }
};
StudyPlan plan_study(const StudyConfig& cfg);
}  // namespace basin
EOF
cat >"$tree/engine/study/plan.cpp" <<'EOF'
#include "study/plan.hpp"
#include "io/schema.hpp"
namespace basin {
StudyConfig StudyPlan::row_config() const { return config; }
StudyPlan plan_study(const StudyConfig& cfg) {
  StudyPlan p;
  p.config = cfg;  // the implicit copy assignment: no code of the repository
  (void)write_all(p.config);
  return p;
}
}  // namespace basin
EOF
cat >"$tree/engine/study/runner.hpp" <<'EOF'
#pragma once
#include <functional>
#include "study/plan.hpp"
namespace basin {
struct RunnerOptions {
  int threads = 1;
};
struct RunContext {
  const StudyPlan& plan;
  int threads;
};
using RowExecutor = std::function<double(const RunContext&)>;
double run_study(const StudyConfig& cfg, const RunnerOptions& opt);
double run_study(const StudyPlan& plan, const RunnerOptions& opt, const RowExecutor& execute);
}  // namespace basin
EOF
cat >"$tree/engine/study/runner.cpp" <<'EOF'
#include "study/runner.hpp"
#include "perturb/kind.hpp"
namespace basin {
namespace {
double run_rows(const RunContext& c) {
  const StudyConfig row = c.plan.row_config();
  return make_all(row) + c.plan.seed();
}
double helper(const StudyPlan& plan) { return plan.seed(); }
}  // namespace
double run_study(const StudyPlan& plan, const RunnerOptions& opt, const RowExecutor& execute) {
  return execute(RunContext{plan, opt.threads}) + helper(plan) + helper(plan);
}
double run_study(const StudyConfig& cfg, const RunnerOptions& opt) {
  return run_study(plan_study(cfg), opt, run_rows);
}
}  // namespace basin
EOF
# The walk by hand (→ a move; [s] a stay; ↑ a climb on its return; = same file; (r) a read of a
# carrier's own header, model/config.hpp or study/plan.hpp: neither a move nor a stay):
#  run_study(cfg) → plan.cpp:plan_study [s]
#     → io/writer.cpp:write_all [s ↑ io→study]
#        → io/schema.cpp:lambda (v[0].write) [s] → model/config.hpp:seed_of (r)
#        → io/schema.cpp:lambda (v[1].write) [the same dispatch into the same file: no stay]
#                                                           (local(cfg): unresolved)
#  run_study(cfg) → run_study(plan, opt, execute) [=]
#     → run_rows [=] (the parameter execute, bound to run_rows)
#        → plan.cpp:StudyPlan::row_config [s]
#        → perturb/registry.cpp:make_all [s ↑ perturb→study]
#           → perturb/kind.hpp:Kind::active [s] → model/config.cpp:StudyConfig::has [s ↑]
#           → perturb/a.cpp:A::make [s] (virtual) → model/config.hpp:seed_of (r)
#           → perturb/b.cpp:B::make [s] (virtual: another file, another stay)
#        → study/plan.hpp:StudyPlan::seed (r)
#     → helper [=] → study/plan.hpp:StudyPlan::seed (r)
#     → helper [=, seen]
# 14 moves, 9 stays, 3 climbs, 9 returns, 9 rooms (runner.cpp and the 8 files stayed in),
# 1 unresolved call, 4 reads.
counts() {
  "$py" - "$1" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
print(d["moves"], d["stays"], d["climbs"], d["returns"], d["rooms"], len(d["unresolved"]))
EOF
}
want="14 9 3 9 9 1"
"$py" "$walk" --source-dir "$tree" --json >planted.json 2>planted.err
check "planted engine: the walk runs" test $? -eq 0
got="$(counts planted.json 2>&1)"
check "planted engine: moves stays climbs returns rooms unresolved = $want (got $got)" \
  test "$got" = "$want"
[ "$got" = "$want" ] && : || { "$py" "$walk" --source-dir "$tree"; cat planted.err; }
"$py" "$walk" --source-dir "$tree" --json --all-sources >planted_all.json 2>/dev/null
got_all="$(counts planted_all.json 2>&1)"
check "planted engine, every source parsed: the same counts (got $got_all)" test "$got_all" = "$want"
"$py" "$walk" --source-dir "$tree" >planted.txt 2>/dev/null
check "planted engine: the summary line" \
  grep -qx "walk: 9 stays in 9 rooms, 3 climbs, 9 returns (4 reads of the carriers' own headers not counted)" planted.txt
check "planted engine: the climb back from model/config.cpp into the perturb header is marked" \
  grep -q "perturb/kind.hpp:Kind::active → model/config.cpp:StudyConfig::has  \[stay\].*↑ climb model → perturb" planted.txt
check "planted engine: both overrides of the virtual make" \
  test "$(grep -c '(virtual)' planted.txt)" -eq 2
"$py" "$walk" --source-dir "$tree" --max-climbs 2 --max-stays 9 >/dev/null 2>limit.err
rc=$?
check "planted engine: 3 climbs over --max-climbs 2 exits 1 (exit $rc)" test "$rc" -eq 1
check "planted engine: the message names the limit" grep -q -- "--max-climbs 2" limit.err
"$py" "$walk" --source-dir "$tree" --max-climbs 3 --max-stays 9 >/dev/null 2>&1
check "planted engine: at the limits exits 0" test $? -eq 0

# ---- 3. The engine ------------------------------------------------------------------------------
"$py" "$walk" --source-dir "$src" --max-climbs 8 --max-stays 30 --top 10 >walk.txt 2>walk.err
rc=$?
sed -n '/^top /,$p' walk.txt
cat walk.err
check "the engine's config walk: at most 8 climbs and 30 stays ($(tail -1 walk.txt))" \
  test "$rc" -eq 0
finish
