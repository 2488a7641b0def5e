#!/usr/bin/env bash
# Every entry point refuses what the CLI refuses (docs/MODEL.md#failure-behaviour):
#  * integer options are parsed with their range, never wrapped (a negative number, 2^64, a
#    fraction are usage errors), floats refuse NaN and infinities where they are meaningless;
#  * `-o ""` and `--shard ""` are usage errors, not the default;
#  * a config larger than 16 MiB is refused without reading it all (/dev/zero, an endless
#    pipe into `validate -`), under a memory limit that reading it whole would exceed;
#  * every sweep row passes validate: control.delay swept above the period, the period swept
#    below the delay or to 0 are exit 2 before any work;
#  * values no satellite has: rtol or atol of 1e308, min_step beyond the horizon, a period of
#    5e-324 s;
#  * a key of 1 MB gives a message of bounded length;
#  * falsify checks its outputs before the search (a name that is no study name, a missing
#    directory, a directory), does not allocate its whole budget up front, and stops on Ctrl-C;
#    `report -o DIR` is refused before Python starts;
#  * `merge` names a .partial journal for what it is and a missing part as exit 2, and says
#    what differs between two parts' configs;
#  * a stored outcome code this build does not know is shown as that code, not -1;
#  * `report` names the dataset that is damaged.
set -uo pipefail
source "$(dirname "$0")/common.sh"
source "$here/writers.sh"
prepare_writers

# Integers: ranges and no wrap-around.
for bad_value in -1 18446744073709551616 1.5 "" 0x10; do
  expect 2 "falsify --refine '$bad_value'" falsify fz.toml --quiet --refine "$bad_value"
done
expect 2 "falsify --refine-designs -1" falsify fz.toml --quiet --refine-designs -1
expect 2 "falsify --top -1" falsify fz.toml --quiet --top -1
expect 2 "falsify --seed=-1" falsify fz.toml --quiet --seed=-1
expect 2 "falsify --seed 18446744073709551616" falsify fz.toml --quiet --seed 18446744073709551616
expect 2 "falsify --seed 2^63 (seeds are below 2^63, as in [study] seed)" falsify fz.toml --quiet \
  --seed 9223372036854775808
expect 2 "falsify --configs -1" falsify fz.toml --quiet --configs -1
expect 2 "falsify --fresh-runs 0" falsify fz.toml --quiet --fresh-runs 0
expect 0 "falsify --seed 0 --refine 0 --top 1 are fine" falsify fz.toml --quiet --seed 0 --refine 0 --top 1
expect 2 "run --samples -1" run "$tiny" -o s.h5 --quiet --samples -1
expect 2 "run --samples 18446744073709551616" run "$tiny" -o s.h5 --quiet --samples 18446744073709551616
expect 2 "run -j -1" run "$tiny" -o s.h5 --quiet -j -1
expect 2 "compare --paired --list -1" compare ref.h5 base.h5 --paired --list -1
expect 2 "sensitivity --bins -1" sensitivity ref.h5 --bins -1
expect 2 "replay INDEX 2^64" replay ref.h5 18446744073709551616
expect 2 "equilibria --seed 2^64" equilibria "$tiny" --seed 18446744073709551616
expect 2 "equilibria --sweep-row -1" equilibria "$tiny" --sweep-row -1
check "nothing was written by the refused runs" test ! -e s.h5 -a ! -e s.h5.partial
# Floats: NaN and infinities.
expect 2 "falsify --claim p_converged --p nan" falsify fz.toml --quiet --claim p_converged --p nan
expect 2 "falsify --claim p_converged --p inf" falsify fz.toml --quiet --claim p_converged --p inf
expect 2 "compare --alpha nan" compare ref.h5 base.h5 --alpha nan
expect 2 "sensitivity --confidence nan" sensitivity ref.h5 --confidence nan
expect 2 "plan --p nan" plan --p nan
expect 2 "plan --confidence nan" plan --p 0.9 --confidence nan
expect 2 "check --require 'p_converged>=nan'" check ref.h5 --require 'p_converged>=nan'

# Empty option values are errors, not the default.
expect 2 "run -o ''" run "$tiny" -o "" --quiet
check "... and the default output was not written" test ! -e results
expect 2 "run --shard ''" run "$tiny" --shard "" -o sh.h5 --quiet
check "... and nothing ran" test ! -e sh.h5 -a ! -e sh.h5.partial

# Bounded config text: refused at 16 MiB, never read whole. The memory limit (1 GiB of
# address space) is far above what basin needs and far below what reading /dev/zero whole takes.
(ulimit -v 1048576 && "$basin" validate /dev/zero) >out.txt 2>err.txt
rc=$?
((rc == 2)) && grep -q "16 MiB" err.txt && ok "validate /dev/zero: exit 2, says the limit" ||
  bad "validate /dev/zero: exit $rc; $(head -c 200 err.txt)"
(ulimit -v 1048576 && yes '# a comment' | "$basin" validate -) >out.txt 2>err.txt
rc=$?
((rc == 2)) && grep -q "16 MiB" err.txt && ok "an endless pipe into validate -: exit 2, says the limit" ||
  bad "endless pipe: exit $rc; $(head -c 200 err.txt)"
{
  cat "$tiny"
  head -c $((16 * 1024 * 1024)) /dev/zero | tr '\0' '#'
} >huge.toml
expect 2 "a study file of 16 MiB and more" run huge.toml -o huge.h5 --quiet
check "... refused before any work" test ! -e huge.h5.partial

# Every sweep row passes validate.
sampled() { # sampled NAME PERIOD DELAY SWEEP_PARAMETER VALUES
  cat >"$1.toml" <<EOF
[study]
name = "$1"
samples = 4
[plant]
inertia = [4.0, 5.0, 6.0]
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
period = $2
delay = $3
[initial]
attitude = "uniform"
[integrator]
t_final = 20.0
[sweep]
parameter = "$4"
values = $5
EOF
}
sampled delay_sweep 0.1 0.0 control.delay "[0.05, 0.5]"
expect 2 "control.delay swept to 0.5 with period 0.1" validate delay_sweep.toml
grep -q "sweep" err.txt && grep -q "0.5" err.txt && ok "the message names the sweep row's value" ||
  bad "message: $(head -c 300 err.txt)"
expect 2 "... and run refuses it before any work" run delay_sweep.toml -o d.h5 --quiet
check "no journal" test ! -e d.h5.partial
sampled period_sweep 0.1 0.05 control.period "[0.1, 0.01]"
expect 2 "control.period swept below the delay" validate period_sweep.toml
sampled period_zero 0.1 0.05 control.period "[0.1, 0.0]"
expect 2 "control.period swept to 0 with a delay" validate period_zero.toml
sampled period_ok 0.1 0.05 control.period "[0.1, 0.2]"
expect 0 "a period sweep that keeps period >= delay is valid" validate period_ok.toml

# Values that no satellite has.
with_integrator() { # with_integrator NAME LINES...: tiny.toml with another [integrator]
  "$py" - "$tiny" "$@" <<'PY'
import re, sys
src, name, lines = sys.argv[1], sys.argv[2], sys.argv[3:]
text = open(src).read().replace('name = "tiny"', f'name = "{name}"')
text = re.sub(r"\[integrator\]\n(?:[^\[].*\n|\n)*", "[integrator]\n" + "\n".join(lines) + "\n\n", text)
open(name + ".toml", "w").write(text)
PY
}
with_integrator rtol_huge 'rtol = 1e308' 't_final = 60.0'
expect 2 "rtol = 1e308" validate rtol_huge.toml
grep -q "integrator.rtol" err.txt && ok "names integrator.rtol" || bad "message: $(head -c 300 err.txt)"
with_integrator atol_huge 'atol = 1e308' 't_final = 60.0'
expect 2 "atol = 1e308" validate atol_huge.toml
with_integrator min_step 'min_step = 100.0' 't_final = 60.0'
expect 2 "min_step beyond t_final" validate min_step.toml
grep -q "integrator.min_step" err.txt && ok "names integrator.min_step" || bad "message: $(head -c 300 err.txt)"
sampled tiny_period 5e-324 0.0 control.kd "[1.0]"
expect 2 "control.period = 5e-324" validate tiny_period.toml
grep -q "control.period" err.txt && ok "names control.period" || bad "message: $(head -c 300 err.txt)"

# A key of 1 MB: the message stays short.
{
  cat "$tiny"
  printf '%s = 1\n' "$(head -c 1048576 /dev/zero | tr '\0' 'k')"
} >longkey.toml
expect 2 "a key of 1 MB" validate longkey.toml
size=$(wc -c <err.txt)
((size < 2000)) && grep -q '…' err.txt && ok "its message is $size bytes, the key cut with an ellipsis" ||
  bad "the message is $size bytes: $(head -c 300 err.txt)"

# falsify checks its outputs before the search: a budget it could not finish in the test's
# time, so a check made after the search shows as a timeout.
sed -e 's/^configs = 6/configs = 10000000/' fz.toml >fz_huge.toml
up_front() { # up_front WHAT ARGS...: exit 2 at once
  local what=$1
  shift
  timeout -s KILL 30 "$basin" falsify fz_huge.toml --quiet "$@" >out.txt 2>err.txt
  local rc=$?
  ((rc == 2)) && ok "falsify $what: refused before the search (exit 2): $(head -c 120 err.txt)" ||
    bad "falsify $what: exit $rc (137: killed by the time limit, the search ran); $(head -c 200 err.txt)"
}
up_front '--write-study "my study.toml"' --write-study "my study.toml"
up_front '-o /nonexistent/x.h5' -o /nonexistent/x.h5
mkdir -p adir
up_front '-o DIR' -o adir
up_front '--write-study DIR' --write-study adir
expect 2 "report -o DIR" report ref.h5 -o adir
check "... leaves no DIR.tmp" test ! -e adir.tmp
# Memory grows with the work done: a budget of 10^8 designs starts under a 1 GiB address-space
# limit (allocating it up front needs about 24 GB), and Ctrl-C stops it like `run`.
(
  ulimit -v 1048576
  exec "$basin" falsify fz.toml --quiet --configs 100000000 >out.txt 2>err.txt
) &
pid=$!
sleep 1
kill -INT $pid 2>/dev/null
wait $pid
rc=$?
((rc == 130)) && grep -q "interrupted" err.txt && ok "falsify --configs 1e8: runs, and Ctrl-C ends it (exit 130)" ||
  bad "falsify --configs 1e8: exit $rc; $(head -c 300 err.txt)"

# merge: a .partial journal, a missing part, two configs.
# The journal a killed shard leaves.
"$basin" run "$studies/kill.toml" --shard 1/2 -o kj.h5 --quiet --threads 1 >/dev/null 2>&1 &
pid=$!
wait_rows kj.h5.partial 5 20
kill -KILL $pid 2>/dev/null
wait $pid 2>/dev/null
expect 2 "merge of a .partial journal" merge m.h5 kj.h5.partial
grep -q "journal" err.txt && grep -q -- "--resume" err.txt && ok "says it is an unfinished shard's journal and how to finish it" ||
  bad "message: $(head -c 300 err.txt)"
expect 2 "merge of a part that does not exist" merge m.h5 p1.h5 nonexist.h5
grep -q "nonexist.h5" err.txt && ok "names it" || bad "message: $(head -c 300 err.txt)"
sed -e 's/^seed = 4242/seed = 4242\n# another comment/' "$tiny" >other.toml
"$basin" run other.toml --shard 2/2 -o o2.h5 --quiet >/dev/null 2>&1
expect 2 "merge of parts of two configs" merge m.h5 p1.h5 o2.h5
grep -q "vs )" err.txt && bad "the message has an empty side: $(head -c 300 err.txt)" ||
  ok "the message names both sides: $(grep -o 'config texts differ[^;]*' err.txt | head -c 200)"
check "no merged file" test ! -e m.h5

# A stored outcome code this build does not know (a newer basin's), and a damaged dataset.
cp ref.h5 o99.h5
"$py" - <<'PY'
import h5py, numpy as np
with h5py.File("o99.h5", "r+") as f:
    d = f["samples/outcome"]
    a = d[()]
    a[0] = 99
    d.id.write(h5py.h5s.ALL, h5py.h5s.ALL, a.astype(np.int8), mtype=h5py.h5t.STD_I8LE)
PY
for cmd in "check o99.h5" "compare o99.h5 base.h5"; do
  "$basin" $cmd >out.txt 2>err.txt
  grep -q "code 99 (unknown" err.txt && ! grep -q "code -1" err.txt && ok "$cmd: says code 99 (unknown)" ||
    bad "$cmd: $(head -c 300 err.txt)"
done
cp ref.h5 short_outcome.h5
"$py" - <<'PY'
import h5py
with h5py.File("short_outcome.h5", "r+") as f:
    s = f["samples"]
    d = s["outcome"][()]
    del s["outcome"]
    s.create_dataset("outcome", data=d[:100])
PY
"$basin" report short_outcome.h5 -o so.html >out.txt 2>err.txt
rc=$?
((rc == 2)) && grep -q "/samples/outcome" err.txt && ok "report names /samples/outcome as the damaged dataset (exit 2, as the package refuses what is no valid results file)" ||
  bad "report of a short outcome: exit $rc; $(head -c 300 err.txt)"
check "... and writes no report" test ! -e so.html
finish
