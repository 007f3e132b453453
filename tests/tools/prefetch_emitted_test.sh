#!/usr/bin/env bash
# The read-ahead's prefetches are in the machine code (docs/BENCHMARKS.md,
# stop 13). GCC 12 deleted every prefetch that prefetch_state() made through
# the state's pointers, because the helper issuing them was a separate copy
# it judged free of side effects; the daemon's read-ahead then fetched only
# the subject's first lines and nothing behind them, with no error, no
# warning and no test failing. This counts the prefetch instructions of each
# read-ahead function in a built executable.
#   prefetch_emitted_test.sh EXECUTABLE
set -euo pipefail
exe=$1
if [ "$(uname -m)" != x86_64 ]; then
  echo "counts x86-64 prefetch instructions; this is $(uname -m): skipped"
  exit 77
fi
if ! command -v objdump >/dev/null; then
  echo "objdump not found (binutils): skipped"
  exit 77
fi
dump=$(objdump -d -C --no-show-raw-insn "$exe")
status=0
# function (as objdump -C names it, up to its '(') and the fewest prefetches
check() {
  local name=$1 least=$2 count
  count=$(printf '%s\n' "$dump" | awk -v name="<$name(" '
    index($0, name) && /^[0-9a-f]+ </ { inside = 1; next }
    inside && /^$/ { inside = 0 }
    inside && /:[ \t]+prefetch/ { n++ }
    END { print n + 0 }')
  if [ "$count" -lt "$least" ]; then
    echo "FAIL: $name has $count prefetch instructions, fewer than $least"
    status=1
  else
    echo "ok: $name has $count prefetch instructions (at least $least)"
  fi
}
# The state's own lines (a loop and its last line: 2, or 6 when -O3 unrolls
# the loop over sizeof(SubjectState), 344 bytes), then the low-pass lanes, the
# ring slot read, the one written and the action tracks, each a loop and its
# last line: 10 or more. With the four regions gone, 6 at most.
check "restyle::prefetch_state" 8
# The payload (a loop), the subject's first lines (a loop, and its last).
check "restyle::daemon::Daemon::Impl::prefetch_subject" 3
# Beside its call of prefetch_state (another file's, so not inlined without
# LTO, which this project does not use): the style's name on the heap, which
# the output frame copies (a loop and its last line; stop 14).
check "restyle::daemon::Daemon::Impl::prefetch_state_of" 2
exit $status
