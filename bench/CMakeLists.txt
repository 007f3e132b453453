# SPDX-License-Identifier: MIT
# Benchmarks (issue 5): built with -DRESTYLE_BUILD_BENCH=ON, never run by the test command.

# restyle_add_bench(name sources...): a Google Benchmark program linked to the libraries.
function(restyle_add_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE restyle::io benchmark::benchmark)
  restyle_target_defaults(${name})
endfunction()
