# Shared by the writer tests (writers_test.sh, writers_full_disk_test.sh,
# writers_signals_test.sh): sourced after common.sh, not run. Every command of basin that writes
# a file, each as three functions of the same name:
#
#   in_W            makes a fresh copy of the writer's input in the current directory and
#                   prints its name (the input an output could collide with)
#   run_W IN OUT [FLAGS...]   runs the writer on input IN with output OUT (with EXEC=exec, in
#                   place of the shell that calls it: `(EXEC=exec; run_W ...) &` makes $! basin's)
#   valid_W OUT     exit 0 iff OUT is a complete output of that writer
#
# and prepare_writers, which makes what they read (ref.h5, base.h5, the parts p1.h5, p2.h5, the
# falsify study fz.toml) in the current directory. Outputs are given names whose suffix is the
# writer's format (OUT_SUFFIX[W]), since `sensitivity --plot` picks its format from it.
writers=(run merge replay falsify_o falsify_ws report check compare sensitivity)
declare -A OUT_SUFFIX=([run]=h5 [merge]=h5 [replay]=csv [falsify_o]=h5 [falsify_ws]=toml
  [report]=html [check]=xml [compare]=xml [sensitivity]=svg)

tiny="$studies/tiny.toml"

prepare_writers() {
  "$basin" run "$tiny" -o ref.h5 --quiet >/dev/null 2>&1 || bad "the reference run failed"
  cp ref.h5 base.h5
  "$basin" run "$tiny" --shard 1/2 -o p1.h5 --quiet >/dev/null 2>&1 || bad "shard 1/2 failed"
  "$basin" run "$tiny" --shard 2/2 -o p2.h5 --quiet >/dev/null 2>&1 || bad "shard 2/2 failed"
  cp "$studies/falsify_tiny.toml" fz.toml # a design space searched in tens of milliseconds
}

fresh() { # fresh SRC NAME: a private copy of an input, printed
  cp "$1" "$2" && echo "$2"
}

in_run() { fresh "$tiny" in_run.toml; }
run_run() { ${EXEC:-} "$basin" run "$1" -o "$2" --quiet "${@:3}"; }
in_merge() { fresh p1.h5 in_merge.h5; }
run_merge() { ${EXEC:-} "$basin" merge "$2" "$1" p2.h5 --quiet "${@:3}"; }
in_replay() { fresh ref.h5 in_replay.h5; }
run_replay() { ${EXEC:-} "$basin" replay "$1" 0 --trajectory "$2" "${@:3}"; }
in_falsify_o() { fresh fz.toml in_falsify_o.toml; }
run_falsify_o() { ${EXEC:-} "$basin" falsify "$1" --quiet -o "$2" "${@:3}"; }
in_falsify_ws() { fresh fz.toml in_falsify_ws.toml; }
run_falsify_ws() { ${EXEC:-} "$basin" falsify "$1" --quiet --write-study "$2" "${@:3}"; }
in_report() { fresh ref.h5 in_report.h5; }
run_report() { ${EXEC:-} "$basin" report "$1" -o "$2" "${@:3}"; }
in_check() { fresh ref.h5 in_check.h5; }
run_check() { ${EXEC:-} "$basin" check "$1" --junit "$2" "${@:3}"; }
in_compare() { fresh ref.h5 in_compare.h5; }
run_compare() { ${EXEC:-} "$basin" compare "$1" base.h5 --junit "$2" "${@:3}"; }
in_sensitivity() { fresh ref.h5 in_sensitivity.h5; }
run_sensitivity() { ${EXEC:-} "$basin" sensitivity "$1" --plot "$2" "${@:3}"; }

h5_complete() {
  "$py" -c '
import sys, h5py
with h5py.File(sys.argv[1], "r") as f:
    sys.exit(0 if f.attrs.get("format") == "basin-results" and
             ("samples" not in f or f.attrs.get("complete") == 1) else 1)' "$1" 2>/dev/null
}
xml_ok() { "$py" -c 'import sys, xml.etree.ElementTree as E; E.parse(sys.argv[1])' "$1" 2>/dev/null; }
valid_run() { h5_complete "$1"; }
valid_merge() { h5_complete "$1"; }
valid_falsify_o() { h5_complete "$1" && "$py" -c '
import sys, h5py
sys.exit(0 if "falsify" in h5py.File(sys.argv[1], "r") else 1)' "$1"; }
valid_replay() {
  [[ $(head -c 13 "$1") == "t,omega_rel_x" ]] && [[ $(tail -c 1 "$1" | od -An -c | tr -d ' ') == '\n' ]] &&
    (($(wc -l <"$1") > 100))
}
valid_falsify_ws() { "$basin" validate "$1" >/dev/null 2>&1; }
valid_report() { [[ -f $1 ]] && tail -c 200 "$1" | grep -q '</html>'; }
valid_check() { xml_ok "$1" && grep -q '<testsuites' "$1"; }
valid_compare() { valid_check "$1"; }
valid_sensitivity() { xml_ok "$1" && grep -q '<svg' "$1"; }

# wrote_nothing OUT: no file under OUT's name and none of basin's names beside it.
wrote_nothing() {
  local f
  for f in "$1" "$1.tmp" "$1.lock"; do
    if [[ -e $f || -L $f ]]; then
      echo "  left: $f" >&2
      return 1
    fi
  done
}
