#!/usr/bin/env bash
# Every per-run metric first-class (docs/STATISTICS.md, "Distributions of a metric" and
# "Requirements on a metric"): on tests/data/studies/hardware.toml (torque limits, sampled
# control with delay, star-tracker and gyro noise; 40 runs, here 300) `inspect` prints the
# metric table with order-statistic intervals and `inspect --json` the same numbers in SI;
# `check --require "err_n_rms_window.pQ <= X deg"` passes just above the bound that decides it
# and fails just below (exit 0 and 1), as does `torque_peak.max`; JUnit has one testcase per
# requirement; malformed bounds are exit 2 naming what is wrong. Then `compare --paired` of law
# (1.4) against the quaternion PD law on the same samples reports the pointing difference with
# its Hodges–Lehmann interval, and the two-sample compare tests every metric.
#
# Nothing depends on sampling luck: the seeds are fixed and the bounds are computed from the
# file itself (the exact exceedance rule), not guessed.
#
# Usage: metrics_test.sh BASIN_EXE SCRATCH_DIR   (env BASIN_SOURCE_DIR: the source tree)
set -uo pipefail

basin=${1:?usage: metrics_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: metrics_test.sh BASIN_EXE SCRATCH_DIR}
here=$(cd "$(dirname "$0")" && pwd)
src=${BASIN_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
py=/usr/bin/python3

source "$here/../support/harness.sh"
enter_scratch "$scratch"

has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 600 "$1")"; fi
}
json_is() {
  if "$py" -c 'import json, sys, math
j = json.load(open(sys.argv[1]))
sys.exit(0 if eval("(" + sys.argv[2] + ")") else 1)' "$1" "$2" 2>json_err.txt; then
    ok "$3"
  else
    bad "$3: \`$2\` is not true of $1: $(head -c 600 "$1") $(head -c 400 json_err.txt)"
  fi
}

sed -e 's/^samples = 40/samples = 300/' "$src/tests/data/studies/hardware.toml" >hw.toml
if ! "$basin" run hw.toml -o hw.h5 --quiet 2>run_err.txt; then
  bad "basin run hw.toml: $(head -c 300 run_err.txt)"
  finish
  exit
fi

# --- inspect: the metric table, text and JSON ---------------------------------------------
expect 0 "inspect prints the metric table" inspect hw.h5
cp out.txt inspect.txt
has inspect.txt "^metrics per run \(quantiles with their 95% order-statistic intervals" \
  "inspect: the table's heading names the intervals"
has inspect.txt "^  err_n_rms_window +deg +300 " "inspect: err_n_rms_window in deg over 300 runs"
has inspect.txt "^  torque_peak +N\*m +300 " "inspect: torque_peak in N*m"
has inspect.txt "^  t_settle +s +[0-9]+(/300)? " "inspect: t_settle over the converged runs (n/N when some did not)"
has inspect.txt "p99.73 needs n >= 1365 runs" "inspect: states when p99.73 has both ends"
expect 0 "inspect --json" inspect --json hw.h5
cp out.txt inspect.json
json_is inspect.json 'j["schema_version"] == 2 and j["metrics"]["confidence"] == 0.95
  and len(j["metrics"]["rows"]) == 1 and j["metrics"]["rows"][0]["sweep_index"] is None' \
  "inspect --json: metrics, one row without a sweep"
json_is inspect.json '[m for m in j["metrics"]["rows"][0]["metrics"] if m["name"] == "err_n_rms_window"][0]["units"] == "rad"' \
  "inspect --json: the unit of a pointing metric is rad"
# With 300 runs p99.73 has no upper end at 95 % (that needs 1365): null, and the lower is a value.
json_is inspect.json 'all(m["p99.73"]["ci_high"] is None for m in j["metrics"]["rows"][0]["metrics"] if m["n"] < 1365)
  and all(m["p50"]["ci_low"] <= m["p50"]["estimate"] <= m["p50"]["ci_high"] for m in j["metrics"]["rows"][0]["metrics"] if m["n"] >= 6)' \
  "inspect --json: unbounded ends are null, the median lies in its interval"

# --- check --require on the two sides of the decisive value --------------------------------
# The exceedance rule: the bound passes iff E = #{x > X} <= allowed(n, q, c). The smallest X
# that passes is the order statistic x_(n - allowed); a bound a hair above passes, one a hair
# below it fails.
"$py" - hw.h5 >bounds.txt <<'EOF'
import sys, math, h5py
import numpy as np
from statistics import NormalDist
f = h5py.File(sys.argv[1], "r")
x = np.sort(np.asarray(f["samples/err_n_rms_window"][:]) * 180 / math.pi)
n, q, c = x.size, 0.95, 0.95
# allowed: the largest E with P(Binom(n, 1 - q) <= E) <= 1 - c, by direct summation.
def cdf(e):
    return sum(math.comb(n, k) * (1 - q) ** k * q ** (n - k) for k in range(e + 1))
allowed = max(e for e in range(n) if cdf(e) <= 1 - c)
x_dec = x[n - allowed - 1]
t = np.asarray(f["samples/torque_peak"][:]).max(axis=1)
print(f"{x_dec * (1 + 1e-9):.17g} {x_dec * (1 - 1e-6):.17g} {t.max() * (1 + 1e-9):.17g} {t.max() * (1 - 1e-6):.17g} {allowed}")
EOF
read -r above below tabove tbelow allowed <bounds.txt
echo "decisive err_n_rms_window p95: pass at $above deg, fail at $below deg (allowed $allowed)"
expect 0 "check: err_n_rms_window.p95 just above the decisive value passes" \
  check hw.h5 --require "err_n_rms_window.p95 <= $above deg"
has out.txt "err_n_rms_window.p95 <= .* deg: estimate .* upper bound .* runs above, at most $allowed may be  PASS" \
  "check: the text gives the estimate, the bound, the exceedances and what is allowed"
expect 1 "check: err_n_rms_window.p95 just below the decisive value fails" \
  check hw.h5 --require "err_n_rms_window.p95 <= $below deg"
expect 0 "check: torque_peak.max above the sample max passes" \
  check hw.h5 --require "torque_peak.max <= $tabove N*m"
expect 1 "check: torque_peak.max below the sample max fails" \
  check hw.h5 --require "torque_peak.max <= $tbelow N*m"
has out.txt "decided without a confidence" "check: .max says it has no confidence"
# p99.73 at 95 % needs 1109 runs even with none above: 300 cannot show it.
expect 1 "check: p99.73 with 300 runs cannot pass" check hw.h5 --require "err_n_rms_window.p99.73 <= 90 deg"
has out.txt "that needs n >= 1109" "check: says how many runs p99.73 needs"
expect 0 "check: the same bound in rad, arcsec agree" check hw.h5 \
  --require "err_n_rms_window.p95 <= $(echo "$above * 3600 * 1.0000001" | bc -l) arcsec"
# omega0 = 1: one orbit is 6.28 s, and the runs settle in about 25 s (4 orbits).
expect 0 "check: t_settle in orbits, with the old grammar beside it" check hw.h5 \
  --require "t_settle.p50 <= 5 orbit" --require "p_converged >= 0.5"
expect 1 "check: t_settle in orbits fails below" check hw.h5 --require "t_settle.p50 <= 3 orbit"
expect 0 "check --json" check hw.h5 --json --require "err_n_rms_window.p95 <= $above deg" \
  --require "torque_peak.max <= $tabove N*m"
cp out.txt check.json
json_is check.json 'j["pass"] and [v["requirement"] for v in j["verdicts"]] == ["metric", "metric"]
  and j["verdicts"][0]["statistic"] == "p95" and j["verdicts"][0]["units"] == "deg"
  and j["verdicts"][0]["allowed"] == '"$allowed"' and j["verdicts"][1]["statistic"] == "max"' \
  "check --json: the metric verdicts with statistic, units and allowed"
expect 1 "check --junit: one testcase per requirement" check hw.h5 --junit junit.xml \
  --require "err_n_rms_window.p95 <= $above deg" --require "torque_peak.max <= $tbelow N*m" \
  --require "p_converged >= 0.5"
check "junit: 3 testcases, 1 failure" "$py" -c '
import sys, xml.etree.ElementTree as ET
s = ET.parse("junit.xml").getroot()
s = s if s.tag == "testsuite" else s.find("testsuite")
cases = s.findall("testcase")
names = [c.get("name") for c in cases]
fails = [c.get("name") for c in cases if c.find("failure") is not None]
sys.exit(0 if len(cases) == 3 and len(fails) == 1 and fails[0].startswith("torque_peak.max") else 1)'
# [requirements] metrics in the study file decides the same way.
sed "/^\[convergence\]/i [requirements]\nmetrics = [\"err_n_rms_window.p95 <= $above deg\", \"torque_peak.max <= $tabove N*m\"]\n" hw.toml >req.toml
if "$basin" run req.toml -o req.h5 --quiet 2>run_err.txt; then
  expect 0 "check: [requirements] metrics from the stored config" check req.h5
else
  bad "basin run req.toml: $(head -c 300 run_err.txt)"
fi

# --- bad bounds: exit 2, naming the problem --------------------------------------------------
expect 2 "check: a unit of another dimension" check hw.h5 --require "err_n_rms_window.p95 <= 1 N*m"
has err.txt "not a unit of err_n_rms_window .*deg" "check: the message lists the angle units"
expect 2 "check: an unknown metric" check hw.h5 --require "pointing.p95 <= 1 deg"
has err.txt "unknown metric .pointing." "check: names the unknown metric"
expect 2 "check: a metric without its unit" check hw.h5 --require "torque_rms.p95 <= 1"
expect 2 "check: a wheel metric on a rigid plant" check hw.h5 --require "wheel_momentum_max.max <= 1 N*m*s"
has err.txt "does not store the metric wheel_momentum_max" "check: says the file has no such metric"
printf '[requirements]\nmetrics = ["torque_peak.p95 <= 1 deg"]\n' >bad.toml
sed -n '1,/^\[convergence\]/p' hw.toml | sed '$d' >bad_study.toml
cat bad.toml >>bad_study.toml
expect 2 "validate: a bad [requirements] metrics entry" validate bad_study.toml
has err.txt "requirements.metrics\[0\]" "validate: names the entry"

# --- paired: law (1.4) against the quaternion PD law on the same samples -------------------
sed -e 's/^samples = 40/samples = 60/' -e 's/^law = "full_state"/law = "quaternion_pd"\nkp = 13.0/' \
  "$src/tests/data/studies/hardware.toml" >pd.toml
sed -e 's/^samples = 40/samples = 60/' "$src/tests/data/studies/hardware.toml" >seed.toml
for s in seed pd; do "$basin" run $s.toml -o $s.h5 --quiet 2>run_err.txt || bad "run $s: $(head -c 300 run_err.txt)"; done
"$basin" compare --paired --json seed.h5 pd.h5 >paired.json 2>err.txt
rc=$?
if ((rc == 0 || rc == 1)); then ok "compare --paired law (1.4) vs PD runs (exit $rc)"; else bad "compare --paired: exit $rc $(head -c 300 err.txt)"; fi
json_is paired.json 'any(t["test"] == "err_n_rms_window" and t["tested"] and t["units"] == "rad"
  and t["differences"][0]["of"] == "hodges_lehmann"
  and t["differences"][0]["ci_low"] <= t["differences"][0]["estimate"] <= t["differences"][0]["ci_high"]
  and t["n_new"] == 60 for t in j["metric_tests"])' \
  "compare --paired: the pointing difference with its Hodges-Lehmann interval"
"$basin" compare --paired seed.h5 pd.h5 >paired.txt 2>&1
has paired.txt "^  err_n_rms_window +[-+][0-9.e+-]+ deg \[[-+][0-9.e+-]+, [-+][0-9.e+-]+\]  p = " \
  "compare --paired text: err_n_rms_window A - B in deg with its interval"
# Two-sample: another seed; every metric is tested, with the quantile differences.
sed 's/^seed = 9090/seed = 9091/' seed.toml >seed2.toml
"$basin" run seed2.toml -o seed2.h5 --quiet 2>run_err.txt || bad "run seed2: $(head -c 300 run_err.txt)"
"$basin" compare --json seed2.h5 seed.h5 >two.json 2>err.txt
rc=$?
if ((rc == 0 || rc == 1)); then ok "compare of two seeds runs (exit $rc)"; else bad "compare: exit $rc $(head -c 300 err.txt)"; fi
json_is two.json 'sorted(t["test"] for t in j["tests"] if t["method"] == "mann_whitney") ==
  sorted(["err_n_final", "err_m_final", "err_n_rms_window", "err_m_rms_window", "err_n_max_window",
  "err_m_max_window", "torque_peak", "torque_peak_x", "torque_peak_y", "torque_peak_z", "torque_rms",
  "control_effort", "saturated_fraction", "omega_rel_max"])
  and all([d["of"] for d in t["differences"]] == ["p50", "p95"] for t in j["tests"] if t["method"] == "mann_whitney" and t["tested"])' \
  "compare: a Mann-Whitney test and the p50, p95 differences of every metric"
finish
