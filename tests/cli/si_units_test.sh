#!/usr/bin/env bash
# Units that cannot mislead (docs/MODEL.md#units): a study with a real orbit's omega0 in SI
# units either sets its time-scale keys or is refused (exit 2) naming them, never run with
# defaults tuned for omega0 = 1; studies/si_leo_smallsat.toml (a 6U CubeSat in LEO) classifies
# its runs exactly as the same study written in orbital time units does, sample for sample,
# and its outcomes mean what they say (converged runs end inside the tolerance, at rest unless
# certified; spurious ones at rest outside it); `validate` warns about criteria implausible for the orbit.
#
# Usage: si_units_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail
basin=${1:?usage: si_units_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: si_units_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
src="$here/../.."
source "$here/../support/harness.sh"
enter_scratch "$scratch"

cat >si_defaults.toml <<'TOML'
[orbit]
omega0 = 0.00113

[plant]
inertia = [0.03, 0.04, 0.05]

[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
TOML
expect 2 "a real orbit's omega0 with the defaults tuned for omega0 = 1 is refused" validate si_defaults.toml
for key in convergence.rate_tol convergence.dwell integrator.t_final initial.omega_rel control.kd; do
  grep -q "$key" err.txt && ok "the message names $key" || bad "the message lacks $key: $(cat err.txt)"
done
grep -q "si_defaults.toml:2:" err.txt && ok "at the line of omega0" || bad "no line: $(cat err.txt)"
expect 2 "run refuses it too, before any work" run si_defaults.toml -o never.h5 --quiet
check "no journal" test ! -e never.h5.partial

# The dwell plays no part where the final window judges the runs: such a study needs no dwell,
# one judged instantaneously does (a gyro bias alone is no noise: the instantaneous rule).
si_base='[orbit]
omega0 = 0.00113
[plant]
inertia = [0.03, 0.04, 0.05]
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
kd = 0.001
period = 1.0
[initial]
omega_rel = { dist = "normal", mean = 0.0, sigma = 1e-4 }
[integrator]
t_final = 30000.0'
printf '%s\n[convergence]\nrate_tol = 1e-7\nrule = "window"\n' "$si_base" >si_window.toml
expect 0 "an SI study judged by the window rule needs no dwell" validate si_window.toml
printf '%s\n[sensor]\nrate_noise = 1e-6\n[convergence]\nrate_tol = 1e-7\n' "$si_base" >si_noise.toml
expect 0 "nor one with sensor noise (the window rule under auto)" validate si_noise.toml
printf '%s\n[sensor]\nrate_bias = [1e-6, 0.0, 0.0]\n[convergence]\nrate_tol = 1e-7\n' "$si_base" >si_bias.toml
expect 2 "one with a gyro bias only is judged instantaneously: its dwell must be set" validate si_bias.toml
grep -q "convergence.dwell" err.txt && ok "the message names convergence.dwell" ||
  bad "the message lacks convergence.dwell: $(cat err.txt)"

# An omega0 sweep that reaches a real orbit's rate needs the keys too.
cat >si_sweep.toml <<'TOML'
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]

[sweep]
parameter = "orbit.omega0"
values = [1.0, 0.001]
TOML
expect 2 "an omega0 sweep down to 0.001 rad/s with the defaults is refused" validate si_sweep.toml

si="$src/studies/si_leo_smallsat.toml"
twin="$src/tests/data/studies/si_leo_smallsat_orbital_units.toml"
expect 0 "the SI study validates" validate "$si"
[[ ! -s err.txt ]] && ok "without warnings" || bad "warnings: $(cat err.txt)"
expect 0 "the SI study runs (400 samples)" run "$si" -o si.h5 --samples 400 --quiet
expect 0 "its twin in orbital time units runs" run "$twin" -o twin.h5 --samples 400 --quiet
/usr/bin/python3 - si.h5 twin.h5 >py.txt 2>&1 <<'PY'
import sys
import h5py
import numpy as np
si, tw = (h5py.File(p, "r") for p in sys.argv[1:3])
a, b = si["samples/outcome"][()], tw["samples/outcome"][()]
agree = float((a == b).mean())
counts = np.bincount(a, minlength=6)
print(f"outcomes SI {counts.tolist()}, orbital units {np.bincount(b, minlength=6).tolist()}, "
      f"agreement {agree:.4f}")
tol = np.radians(0.5)
rate_tol = 1.13e-6
s = si["samples"]
err = np.maximum(s["err_n_final"][()], s["err_m_final"][()])
rate = np.linalg.norm(s["omega_rel_final"][()], axis=1)
bad = []
if agree < 0.99:
    bad.append(f"only {agree:.3f} of the outcomes agree")
if counts[0] < 0.8 * len(a):
    bad.append(f"only {counts[0]} of {len(a)} converged")
if np.any(err[a == 0] >= tol):
    bad.append("a converged run ends outside the tolerance")
if np.any(a == 1) and np.any(err[a == 1] < tol):
    bad.append("a spurious run ends inside the tolerance")
# A certified run stops while still moving (it can never leave the tolerance); every other
# converged run and every spurious one stopped because it was at rest.
at_rest_expected = (a == 1) | ((a == 0) & (s["certified"][()] == 0))
if np.any(rate[at_rest_expected] >= rate_tol):
    bad.append("a run that stopped at rest is not at rest at its end")
if not np.any(a == 1):
    bad.append("no spurious run: the test would not see a misclassification")
print("; ".join(bad) if bad else "ok")
sys.exit(1 if bad else 0)
PY
cat py.txt
check "the SI study classifies as its orbital-units twin, and converged/spurious mean what they say" grep -qx ok <(tail -1 py.txt)

cat >implausible.toml <<'TOML'
[control]
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]

[convergence]
rate_tol = 0.5
TOML
expect 0 "a legal but implausible rate_tol validates" validate implausible.toml
grep -q "warning.*rate_tol" err.txt && ok "with a warning naming rate_tol" || bad "no warning: $(cat err.txt)"
finish
