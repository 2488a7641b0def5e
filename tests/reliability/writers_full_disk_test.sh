#!/usr/bin/env bash
# A full disk for every writer (tests/reliability/writers.sh; docs/MODEL.md#failure-behaviour):
#  * a tmpfs filled to the last byte, in a private mount namespace (`unshare -m`): each writer
#    with its output there exits 3 saying "No space left on device" and leaves nothing under
#    the output's name, no temporary and no lock;
#  * a file size limit (`ulimit -f`): the same, with "File too large" (basin ignores SIGXFSZ, so
#    a write past the limit fails with EFBIG instead of killing it).
# Either part is skipped, saying so, where the machine does not allow it; exit 77 when neither
# can run.
set -uo pipefail
source "$(dirname "$0")/common.sh"
source "$here/writers.sh"
prepare_writers
ran=0

mkdir -p mnt
if unshare -m sh -c "mount -t tmpfs -o size=256k tmpfs '$PWD/mnt'" 2>/dev/null; then
  ran=1
  export basin
  export -f "${writers[@]/#/in_}" "${writers[@]/#/run_}" fresh
  # One namespace for all writers: fill the tmpfs, then try each one, and report per writer.
  unshare -m bash -s "$PWD" "$tiny" "${writers[@]}" >full.txt 2>&1 <<'EOF'
dir=$1 tiny=$2
shift 2
cd "$dir" || exit 90
mount -t tmpfs -o size=256k tmpfs mnt || exit 90
dd if=/dev/zero of=mnt/filler bs=4k 2>/dev/null # until the disk is full
for w in "$@"; do
  case $w in run | merge | falsify_o) sfx=h5 ;; replay) sfx=csv ;; falsify_ws) sfx=toml ;;
    report) sfx=html ;; check | compare) sfx=xml ;; sensitivity) sfx=svg ;; esac
  in=$(in_$w)
  timeout -s KILL 60 bash -c "run_$w \"\$@\"" _ "$in" "mnt/out.$sfx" >/dev/null 2>"err_$w.txt"
  echo "rc_$w=$?"
  echo "left_$w=$(cd mnt && ls -A | grep -F "out.$sfx" | grep -v -x -F "out.$sfx.partial" | tr '\n' ' ')"
  rm -f mnt/out.*
done
EOF
  for w in "${writers[@]}"; do
    rc=$(sed -n "s/^rc_$w=//p" full.txt)
    left=$(sed -n "s/^left_$w=//p" full.txt)
    if [[ $rc == 3 ]] && grep -q "No space left on device" "err_$w.txt"; then
      ok "$w: a full disk: exit 3, says so"
    else
      bad "$w: a full disk: exit ${rc:-none}; $(head -c 300 "err_$w.txt" 2>/dev/null) $(head -c 200 full.txt)"
    fi
    [[ -z ${left// /} ]] && ok "$w: a full disk: nothing left but the journal" || bad "$w: a full disk left: $left"
  done
else
  echo "SKIP: no private mount namespace with a tmpfs here (unshare -m / mount need privilege)"
fi

# A file size limit: 2 KiB, or none at all for the outputs smaller than that.
for w in "${writers[@]}"; do
  sfx=${OUT_SUFFIX[$w]}
  case $w in check | compare | falsify_ws) limit=0 ;; *) limit=2 ;; esac
  in=$(in_$w)
  out="limited.$sfx"
  # stderr through a pipe: under the limit, a message written to a file would fail too.
  { (ulimit -f "$limit" && "run_$w" "$in" "$out") 2>&1 >/dev/null; echo "rc=$?"; } | cat >err.txt
  rc=$(sed -n 's/^rc=//p' err.txt)
  ran=1
  if [[ $rc == 3 ]] && grep -q "File too large" err.txt; then
    ok "$w: ulimit -f $limit: exit 3, says the file is too large"
  else
    bad "$w: ulimit -f $limit: exit $rc (153 is death by SIGXFSZ); $(head -c 300 err.txt)"
  fi
  check "$w: ulimit -f $limit: nothing left under the output's names" wrote_nothing "$out"
  rm -f "$out.partial" "$in"
done
((ran)) || exit 77
finish
