#!/usr/bin/env bash
# One output discipline for every writer (docs/MODEL.md#failure-behaviour): each command that
# writes a file (run, merge, replay --trajectory, falsify -o and --write-study, report, check
# and compare --junit, sensitivity --plot; tests/reliability/writers.sh) is pointed at
#   its own input (by its name, through a symbolic link and through a hard link), a device node
#   (a private one, made with mknod here), a FIFO, a socket, a directory, an existing file
#   without --overwrite, a path whose directory does not exist, "" and `-`;
# each is refused with exit 2 before any work, and nothing is changed. A planted symbolic link
# at the temporary's name (OUT.tmp, and OUT.partial, where falsify wrote before) is never
# followed: the output is written, whole, and the link's target is unchanged. With --overwrite
# an existing regular file is replaced by a complete output. `report IN.html` refuses its
# default output (IN with the suffix .html) when that is IN itself, and `report -o -` writes
# the HTML to stdout.
set -uo pipefail
source "$(dirname "$0")/common.sh"
source "$here/writers.sh"
prepare_writers
printf 'precious\n' >victim
intact() { [[ $(cat victim) == precious ]]; }

# attempt W IN OUT [FLAGS...]: runs writer W (out.txt, err.txt), with a time limit so that a
# writer blocked on a FIFO fails the test instead of hanging it; prints the exit code.
attempt() {
  local w=$1
  shift
  timeout -s KILL 60 bash -c "$(declare -f "run_$w"); basin='$basin'; run_$w \"\$@\"" _ "$@" \
    >out.txt 2>err.txt
  echo $?
}
refused() { # refused WHAT RC: exit 2 with a message
  if [[ $2 == 2 ]] && [[ -s err.txt ]]; then ok "$1: refused (exit 2): $(head -c 150 err.txt)"; else
    bad "$1: exit $2, expected 2; $(head -c 300 err.txt)"
  fi
}

for w in "${writers[@]}"; do
  sfx=${OUT_SUFFIX[$w]}
  # Its own input: by name, through a symbolic link and through a hard link, with and
  # without --overwrite.
  for how in name symlink hardlink; do
    for flag in "" --overwrite; do
      in=$(in_$w)
      cp "$in" orig
      case $how in
        name) out=$in ;;
        symlink) ln -sf "$in" "link.$sfx" && out=link.$sfx ;;
        hardlink) ln -f "$in" "hard.$sfx" && out=hard.$sfx ;;
      esac
      rc=$(attempt "$w" "$in" "$out" $flag)
      refused "$w: its own input (by $how${flag:+, $flag})" "$rc"
      check "$w: its input is unchanged (by $how${flag:+, $flag})" cmp -s "$in" orig
      check "$w: no temporary is left (by $how${flag:+, $flag})" test ! -e "$out.tmp" -a ! -e "$in.tmp"
      rm -f "$in" orig "link.$sfx" "hard.$sfx"
    done
  done

  # Not regular files: a device node, a FIFO, a socket, a directory. With --overwrite too,
  # which replaces only regular files.
  in=$(in_$w)
  for kind in "a device node" "a FIFO" "a socket" "a directory"; do
    case $kind in
      "a device node") mknod odd c 1 3 ;; # a private null device: harmless if written
      "a FIFO") mkfifo odd ;;
      "a socket") "$py" -c 'import socket, sys; socket.socket(socket.AF_UNIX).bind(sys.argv[1])' odd ;;
      "a directory") mkdir odd ;;
    esac
    rc=$(attempt "$w" "$in" odd --overwrite)
    refused "$w: $kind (no hang)" "$rc"
    case $kind in
      "a device node") still="test -c odd" ;;
      "a FIFO") still="test -p odd" ;;
      "a socket") still="test -S odd" ;;
      "a directory") still="test -d odd -a -z \"\$(ls -A odd)\"" ;;
    esac
    check "$w: $kind is still $kind, untouched" bash -c "$still"
    rm -rf odd
  done

  # A path whose directory does not exist: refused, and no directory is made.
  rc=$(attempt "$w" "$in" "nodir/sub/out.$sfx")
  refused "$w: a missing directory" "$rc"
  grep -q "does not exist" err.txt && ok "$w: says the directory does not exist" ||
    bad "$w: message: $(head -c 200 err.txt)"
  check "$w: no directory was created" test ! -e nodir
  # "" and `-` (report alone writes to stdout).
  rc=$(attempt "$w" "$in" "")
  refused "$w: an empty output name" "$rc"
  if [[ $w != report ]]; then
    rc=$(attempt "$w" "$in" -)
    refused "$w: - (stdout)" "$rc"
    check "$w: no file named -" test ! -e ./-
  fi

  # An existing file without --overwrite: refused, unchanged.
  cp victim "existing.$sfx"
  rc=$(attempt "$w" "$in" "existing.$sfx")
  refused "$w: an existing file without --overwrite" "$rc"
  check "$w: the existing file is unchanged" cmp -s "existing.$sfx" victim
  # ... and with --overwrite it is replaced by a complete output.
  rc=$(attempt "$w" "$in" "existing.$sfx" --overwrite)
  [[ $rc == 0 ]] && ok "$w: --overwrite replaces an existing file" ||
    bad "$w: --overwrite: exit $rc; $(head -c 300 err.txt)"
  check "$w: the replacement is complete" "valid_$w" "existing.$sfx"
  check "$w: no temporary is left after --overwrite" test ! -e "existing.$sfx.tmp"
  rm -f "existing.$sfx"

  # Planted symbolic links at the temporaries' names (a dangling one too).
  out=planted.$sfx
  ln -s victim "$out.tmp"
  [[ $w == run || $w == merge ]] || ln -s victim "$out.partial"
  rc=$(attempt "$w" "$in" "$out")
  [[ $rc == 0 ]] && ok "$w: planted links at $out.tmp/.partial: written (exit 0)" ||
    bad "$w: planted links: exit $rc; $(head -c 300 err.txt)"
  check "$w: the planted links' target is unchanged" intact
  check "$w: the output is a regular file, complete" test -f "$out" -a ! -L "$out"
  check "$w: ... and complete" "valid_$w" "$out"
  check "$w: the temporary's name is free again" test ! -e "$out.tmp" -a ! -L "$out.tmp"
  rm -f "$out" "$out.tmp" "$out.partial"
  # A dangling link (its target must not be created). Not for the Python writers, whose
  # temporary is basin's (the same code as every other writer's) and whose runs take seconds.
  if [[ $w != report && $w != sensitivity ]]; then
    ln -s does-not-exist "$out.tmp"
    rc=$(attempt "$w" "$in" "$out")
    [[ $rc == 0 ]] && ok "$w: a dangling link at $out.tmp: written" || bad "$w: dangling link: exit $rc"
    check "$w: the dangling link's target was not created" test ! -e does-not-exist
  fi
  rm -f "$out" "$out.tmp" "$in"
done

# report's default output is FILE with the suffix .html: refused when that is FILE itself.
cp ref.h5 self.html
cp self.html orig
"$basin" report self.html >out.txt 2>err.txt
refused "report FILE.html (its default output is its input)" "$?"
check "report: the input is unchanged" cmp -s self.html orig
rm -f self.html orig
# report -o - writes the HTML to stdout, and no file.
"$basin" report ref.h5 -o - >stdout.html 2>err.txt
rc=$?
[[ $rc == 0 ]] && tail -c 200 stdout.html | grep -q '</html>' && ok "report -o -: the HTML on stdout" ||
  bad "report -o -: exit $rc; $(head -c 200 err.txt)"
check "report -o -: no file named -" test ! -e ./-
finish
