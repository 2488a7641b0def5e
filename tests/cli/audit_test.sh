#!/usr/bin/env bash
# `basin validate --audit` (docs/MODEL.md#the-dispersion-audit): every study of studies/ passes
# the dispersion audit (each of its dispersed keys reaches the model; short horizons keep it
# fast), a study whose dispersed key the chosen law ignores fails it with exit 1 naming the key,
# and the option's bad values are usage errors.
#
# Usage: audit_test.sh BASIN_EXE SCRATCH_DIR
set -uo pipefail

basin=${1:?usage: audit_test.sh BASIN_EXE SCRATCH_DIR}
scratch=${2:?usage: audit_test.sh BASIN_EXE SCRATCH_DIR}
if [[ $basin == */* ]]; then
  basin="$(cd "$(dirname "$basin")" 2>/dev/null && pwd)/$(basename "$basin")"
fi
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)

source "$here/../support/harness.sh"
enter_scratch "$scratch"

has() {
  if grep -Eq -- "$2" "$1"; then ok "$3"; else bad "$3: no /$2/ in $1: $(head -c 400 "$1")"; fi
}

# The default horizon, 50 s (the study's t_final when shorter), keeps each study under a second.
for f in "$root"/studies/*.toml; do
  expect 0 "the audit passes on studies/$(basename "$f")" validate --audit "$f"
done
expect 0 "the audit of the quickstart, 5 s" validate --audit --audit-horizon 5 \
  "$root/studies/quickstart.toml"
has out.txt "horizon 5 s" "the table gives the horizon"
has out.txt "^initial\.omega_rel\.x .*reaches the model" "the table names each key checked"
has out.txt "^initial\.attitude .*reaches the model" "the attitude is audited"
has out.txt "every one reaches the model" "the verdict says all keys reach the model"

# Planted: control.K under quaternion_pd with an explicit kp reaches no term of the law.
cat >dead_K.toml <<'TOML'
[study]
name = "dead_K"
samples = 10
[plant]
model = "rigid"
[control]
law = "quaternion_pd"
n = [0.0, 0.0, 1.0]
m = [0.0, 1.0, 0.0]
model_inertia = "exact"
kp = 2.0
K = { dist = "uniform", low = 10.0, high = 20.0 }
kd = { dist = "uniform", low = 2.0, high = 3.0 }
[initial]
attitude = "uniform"
omega_rel = { dist = "normal", mean = 0.0, sigma = 0.1 }
[integrator]
t_final = 20.0
TOML
expect 1 "the audit fails a study with a key the law ignores" validate --audit dead_K.toml
has err.txt "dead_K\.toml.*never reach.*: control\.K$" "the message names the dead key"
has out.txt "^control\.K .*DEAD" "the table marks it dead"
has out.txt "^control\.kd .*reaches the model" "and the live key beside it live"
expect 0 "without --audit the same study is valid" validate dead_K.toml

expect 2 "--audit-horizon 0 is a usage error" validate --audit --audit-horizon 0 dead_K.toml
expect 2 "--audit-horizon needs --audit" validate --audit-horizon 5 dead_K.toml

finish
