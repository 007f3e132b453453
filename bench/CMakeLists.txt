# SPDX-License-Identifier: MIT
# Benchmarks (issue 5): built with -DRESTYLE_BUILD_BENCH=ON, never run by the test command.

# restyle_add_bench(name sources...): a Google Benchmark program linked to the libraries.
function(restyle_add_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE restyle::io benchmark::benchmark)
  restyle_target_defaults(${name})
endfunction()

# Inputs shared by the benchmark programs (libraries and motion built in code).
add_library(restyle_bench_support STATIC bench_support.cpp)
target_include_directories(restyle_bench_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(restyle_bench_support PUBLIC restyle::io)
restyle_target_defaults(restyle_bench_support)
set(RESTYLE_BENCH_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Where ../shared/data is")

# Microbenchmarks: process per frame, protobuf, training, BVH parsing.
restyle_add_bench(restyle_micro micro.cpp alloc_count.cpp)
target_link_libraries(restyle_micro PRIVATE restyle_bench_support)
target_compile_definitions(restyle_micro PRIVATE RESTYLE_SHARED_DIR="${RESTYLE_BENCH_SHARED_DIR}")

# process() in a loop, for valgrind --tool=callgrind instruction counts per frame.
add_executable(restyle_process_loop process_loop.cpp alloc_count.cpp)
target_link_libraries(restyle_process_loop PRIVATE restyle_bench_support)
restyle_target_defaults(restyle_process_loop)

find_package(Threads REQUIRED)
# The bare SUB -> XPUB forwarder (the baseline) and the load generator.
add_executable(restyle_forwarder forwarder.cpp)
target_link_libraries(restyle_forwarder PRIVATE restyle::io CLI11::CLI11)
restyle_target_defaults(restyle_forwarder)
# The same forwarder with restyled's getpid() (daemon/pid_cache.cpp), for
# `load --forwarder`: how much of restyled's lead over the baseline is that
# saving alone (docs/BENCHMARKS.md, stop 16). Not the baseline.
add_executable(restyle_forwarder_cached_pid forwarder.cpp)
target_link_libraries(restyle_forwarder_cached_pid PRIVATE restyle::io restyle_pid_cache CLI11::CLI11)
restyle_target_defaults(restyle_forwarder_cached_pid)
set_target_properties(restyle_forwarder_cached_pid PROPERTIES OUTPUT_NAME forwarder-cached-pid)
add_executable(restyle_load load.cpp)
target_link_libraries(restyle_load PRIVATE restyle_bench_support restyle_loopback_port CLI11::CLI11
  Threads::Threads)
restyle_target_defaults(restyle_load)
add_dependencies(restyle_load restyle_forwarder restyled)
target_compile_definitions(restyle_load PRIVATE
  RESTYLE_FORWARDER_PATH="$<TARGET_FILE:restyle_forwarder>"
  RESTYLE_RESTYLED_PATH="$<TARGET_FILE:restyled>")
set_target_properties(restyle_forwarder PROPERTIES OUTPUT_NAME forwarder)
set_target_properties(restyle_load PROPERTIES OUTPUT_NAME load)
# restyle-replay's pacing: 600 frames at 20 Hz, lateness and drift (docs/BENCHMARKS.md, Replay pacing).
restyle_add_bench(restyle_pacing pacing.cpp)
target_link_libraries(restyle_pacing PRIVATE restyle::replay)
# restyled's frame path (Daemon::handle_input) in a loop, for callgrind counts per frame.
add_executable(restyle_daemon_loop daemon_loop.cpp)
target_link_libraries(restyle_daemon_loop PRIVATE restyle_bench_support restyle::daemon)
restyle_target_defaults(restyle_daemon_loop)
