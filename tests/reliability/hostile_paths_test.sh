#!/usr/bin/env bash
# Hostile paths (docs/MODEL.md#failure-behaviour): basin never writes through a planted
# symbolic link, never replaces its own input, and refuses outputs it cannot write before any
# work: a symlinked OUT.h5.tmp (to a file or dangling), a symlinked OUT.h5.partial or
# OUT.h5.lock, `-o DIR`, `-o` the config itself (also with --overwrite), a config that is a
# directory, empty or only comments; `replay --trajectory` onto an existing file, the results
# file itself, a directory, and a device node.
set -uo pipefail
source "$(dirname "$0")/common.sh"

study="$studies/tiny.toml"
"$basin" run "$study" -o ref.h5 --quiet >/dev/null 2>&1 || bad "reference run failed"
printf 'precious\n' >victim.txt
unchanged() { [[ $(cat victim.txt) == precious ]]; }

# A stale temporary that is a symbolic link (a killed run leaves a real one; an attacker a link).
ln -s victim.txt out.h5.tmp
expect 0 "a symlinked out.h5.tmp is replaced, not followed" run "$study" -o out.h5 --quiet
check "the symlink's target is unchanged" unchanged
check "the output is complete and right" same_samples out.h5 ref.h5
check "no temporary is left" test ! -e out.h5.tmp -a ! -L out.h5.tmp
rm -f out.h5
ln -s does-not-exist out.h5.tmp
expect 0 "a dangling symlinked out.h5.tmp is replaced, not followed" run "$study" -o out.h5 --quiet
check "the dangling link's target was not created" test ! -e does-not-exist
rm -f out.h5

ln -s victim.txt out.h5.partial
expect 2 "a symlinked out.h5.partial is refused without --resume" run "$study" -o out.h5 --quiet
"$basin" run "$study" -o out.h5 --quiet --resume >/dev/null 2>err.txt
rc=$?
((rc == 3)) && ok "a symlinked out.h5.partial is not opened by --resume (exit 3)" ||
  bad "--resume on a symlinked partial: exit $rc; $(head -c 200 err.txt)"
check "its target is unchanged" unchanged
rm -f out.h5.partial out.h5

ln -s victim.txt out.h5.lock
"$basin" run "$study" -o out.h5 --quiet >/dev/null 2>err.txt
rc=$?
((rc == 3)) && ok "a symlinked out.h5.lock is not followed (exit 3)" ||
  bad "symlinked lock: exit $rc; $(head -c 200 err.txt)"
check "its target is unchanged" unchanged
check "nothing was run (no journal)" test ! -e out.h5.partial
rm -f out.h5.lock

mkdir adir
expect 2 "-o DIR is refused" run "$study" -o adir --quiet
check "before any work (no journal)" test ! -e adir.partial
expect 2 "-o DIR/ is refused" run "$study" -o adir/ --quiet
grep -q "directory" err.txt && ok "the message says it is a directory" || bad "message: $(cat err.txt)"

cp "$study" self.toml
expect 2 "-o the config itself is refused" run self.toml -o self.toml --quiet
expect 2 "-o the config itself is refused with --overwrite" run self.toml -o self.toml --overwrite --quiet
check "the config is unchanged" cmp -s self.toml "$study"
check "before any work (no journal)" test ! -e self.toml.partial
ln -s self.toml alias.h5
expect 2 "-o a symlink to the config is refused with --overwrite" run self.toml -o alias.h5 --overwrite --quiet
check "the config is unchanged" cmp -s self.toml "$study"

expect 2 "a directory as the config" validate adir
: >empty.toml
expect 2 "an empty config" validate empty.toml
printf '# nothing but a comment\n\n' >comment.toml
expect 2 "a comment-only config" validate comment.toml
expect 2 "an empty config is refused by run too" run empty.toml -o e.h5 --quiet
check "before any work" test ! -e e.h5.partial

# replay --trajectory
cp victim.txt existing.csv
expect 2 "--trajectory onto an existing file" replay ref.h5 0 --trajectory existing.csv
check "the existing file is unchanged" cmp -s existing.csv victim.txt
cp ref.h5 ref_copy.h5
expect 2 "--trajectory onto the results file itself" replay ref.h5 0 --trajectory ref.h5 --overwrite
check "the results file is unchanged" cmp -s ref.h5 ref_copy.h5
expect 2 "--trajectory onto a directory" replay ref.h5 0 --trajectory adir --overwrite
expect 0 "--trajectory --overwrite replaces an existing file" replay ref.h5 0 --trajectory existing.csv --overwrite
check "with the trajectory" grep -q "^t,omega_rel_x" existing.csv
# A device node (a private full device, as /dev/full): refused, never written or replaced;
# a full disk is tests/reliability/writers_full_disk_test.sh's.
mknod full c 1 7
expect 2 "--trajectory onto a device node is refused" replay ref.h5 0 --trajectory full --overwrite
check "the device node is still a device node" test -c full
rm -f full
expect 2 "replay with a negative index" replay ref.h5 -1
grep -q "not a row number" err.txt && ok "says the index is not a row number" || bad "message: $(cat err.txt)"
expect 2 "plan --failures -1" plan --p 0.99 --failures -1
finish
