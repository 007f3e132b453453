#!/usr/bin/env bash
# restyled answers getpid() from memory (daemon/pid_cache.cpp): for libzmq's
# calls to find that definition rather than the C library's, the executable
# must define it and export it in its dynamic symbol table. A link without
# the file, or one that hides the symbol (a version script,
# -fvisibility=hidden on the file), would bring back three or four system
# calls a frame with no test failing (docs/BENCHMARKS.md, stop 16).
#   pid_cache_linked_test.sh EXECUTABLE
set -euo pipefail
exe=$1
if ! command -v nm >/dev/null; then
  echo "nm not found (binutils): skipped"
  exit 77
fi
if nm -D --defined-only "$exe" | awk '$3 == "getpid" && $2 == "T" { found = 1 } END { exit !found }'; then
  echo "ok: $exe defines and exports getpid"
else
  echo "FAIL: $exe does not export a getpid of its own; libzmq would call the C library's"
  exit 1
fi
