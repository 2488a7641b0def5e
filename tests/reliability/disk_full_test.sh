#!/usr/bin/env bash
# A full disk (docs/MODEL.md#failure-behaviour), in a private mount namespace with a small
# tmpfs (`unshare -m`, `mount -t tmpfs -o size=...`): at sizes where the journal, or only the
# HDF5 file, does not fit, `basin run` exits 3 with "No space left on device" (never a crash),
# leaves no results file and no temporary, and once the disk has room again (remount) `--resume`
# finishes with /samples bit-identical to a run with room. Skipped, with a message, where the
# machine allows no mount namespace (no privilege).
set -uo pipefail
source "$(dirname "$0")/common.sh"

study="$studies/tiny.toml"
"$basin" run "$study" -o ref.h5 --quiet >/dev/null 2>&1 || bad "reference run failed"
mkdir -p mnt
if ! unshare -m sh -c "mount -t tmpfs -o size=64k tmpfs '$PWD/mnt'" 2>/dev/null; then
  echo "SKIP: no private mount namespace with a tmpfs here (unshare -m / mount need privilege)"
  ok "skipped: cannot mount a tmpfs in a private namespace on this machine"
  finish
  exit
fi

# Sizes: the journal (about 140 kB) does not fit; it fits but the HDF5 file does not (several
# sizes, as HDF5 fails at different writes); everything fits.
for size in 32k 100k 160k 200k 240k 300k 2m; do
  unshare -m bash -s "$basin" "$study" "$PWD" "$size" >"case_$size.txt" 2>&1 <<'EOF2'
basin=$1 study=$2 dir=$3 size=$4
mount -t tmpfs -o size=$size tmpfs "$dir/mnt" || exit 90
"$basin" run "$study" -o "$dir/mnt/o.h5" --quiet >/dev/null 2>"$dir/err.txt"
rc=$?
echo "rc=$rc"
ls "$dir/mnt" | sed 's/^/file=/'
mount -o remount,size=10m "$dir/mnt" || exit 91
if ((rc != 0)); then
  "$basin" run "$study" -o "$dir/mnt/o.h5" --quiet --resume >/dev/null 2>>"$dir/err.txt"
  echo "resume_rc=$?"
else
  echo "resume_rc=0"
fi
cp "$dir/mnt/o.h5" "$dir/resumed.h5" 2>/dev/null
EOF2
  rc=$(sed -n 's/^rc=//p' "case_$size.txt")
  files=$(sed -n 's/^file=//p' "case_$size.txt" | tr '\n' ' ')
  resume_rc=$(sed -n 's/^resume_rc=//p' "case_$size.txt")
  if [[ $rc == 0 ]]; then
    [[ $files == "o.h5 " ]] && ok "$size: everything fits, exit 0" || bad "$size: exit 0 but files: $files"
  elif [[ $rc == 3 ]] && grep -q "No space left on device" err.txt; then
    if [[ $files == *o.h5.tmp* || $files == "o.h5 "* || $files == *" o.h5 "* ]]; then
      bad "$size: exit 3 but left: $files"
    else
      ok "$size: disk full: exit 3, says so, leaves only the journal ($files)"
    fi
  else
    bad "$size: exit ${rc:-none} (a crash is 139); $(head -c 300 err.txt) $(cat "case_$size.txt")"
  fi
  if [[ $resume_rc == 0 ]] && same_samples resumed.h5 ref.h5; then
    ok "$size: with room again, the result (resumed if needed) is bit-identical to the reference"
  else
    bad "$size: resume exit ${resume_rc:-none} or its file differs"
  fi
  rm -f resumed.h5 err.txt
done
finish
