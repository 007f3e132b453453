# SPDX-License-Identifier: MIT
include(GoogleTest)

# Real-data tests read ../shared/data beside the checkout and skip when absent.
set(RESTYLE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The read-only shared folder")

add_library(restyle_test_support STATIC support/test_support.cpp)
target_include_directories(restyle_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(restyle_test_support PUBLIC restyle::core restyle_loopback_port GTest::gtest)
target_compile_definitions(restyle_test_support PUBLIC
  RESTYLE_SHARED_DIR="${RESTYLE_SHARED_DIR}")
restyle_target_defaults(restyle_test_support)

function(restyle_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE restyle_test_support restyle::io GTest::gtest_main)
  restyle_target_defaults(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

restyle_add_test(core_test
  core/angles_test.cpp
  core/kinematics_test.cpp
)

restyle_add_test(io_bvh_test io/bvh_test.cpp)
restyle_add_test(support_loopback_port_test support/loopback_port_test.cpp)
restyle_add_test(daemon_test daemon/daemon_test.cpp)
target_link_libraries(daemon_test PRIVATE restyle_daemon)
restyle_add_test(daemon_name_index_test daemon/name_index_test.cpp)
target_link_libraries(daemon_name_index_test PRIVATE restyle_daemon)
restyle_add_test(daemon_slab_test daemon/slab_test.cpp)
target_link_libraries(daemon_slab_test PRIVATE restyle_daemon)
restyle_add_test(daemon_send_buffers_test daemon/send_buffers_test.cpp)
target_link_libraries(daemon_send_buffers_test PRIVATE restyle_daemon)
restyle_add_test(daemon_heap_pages_test daemon/heap_pages_test.cpp)
target_link_libraries(daemon_heap_pages_test PRIVATE restyle_daemon)
# restyled's getpid(), compiled in as restyled has it (not from a library:
# only the executables that define it answer from memory).
restyle_add_test(daemon_pid_cache_test daemon/pid_cache_test.cpp)
target_link_libraries(daemon_pid_cache_test PRIVATE restyle_pid_cache ${CMAKE_DL_LIBS})
restyle_add_test(core_segmentation_test core/segmentation_test.cpp core/score_test.cpp)

restyle_add_test(io_model_file_test io/model_file_test.cpp)
restyle_add_test(io_mapped_file_test io/mapped_file_test.cpp)
restyle_add_test(io_endpoint_test io/endpoint_test.cpp)
restyle_add_test(io_output_file_test io/output_file_test.cpp)
target_link_libraries(io_output_file_test PRIVATE restyle::core)
restyle_add_test(io_frame_wire_test io/frame_wire_test.cpp support/alloc_counter.cpp)
restyle_add_test(core_synth_test core/synth_test.cpp)
restyle_add_test(core_train_test core/train_test.cpp)
restyle_add_test(core_live_filter_test core/live_filter_test.cpp support/alloc_counter.cpp)
# Eigen checks its own heap use inside set_is_malloc_allowed(false) scopes.
target_compile_definitions(core_live_filter_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
restyle_add_test(tools_eval_test tools/eval_test.cpp)
target_link_libraries(tools_eval_test PRIVATE restyle::tools)
restyle_add_test(tools_cli_test tools/cli_test.cpp)
target_link_libraries(tools_cli_test PRIVATE restyle::tools)
# Walk -> run -> walk on the real takes through the live filter (skips without ../shared/data).
restyle_add_test(core_live_switch_test core/live_switch_test.cpp)
# The real restyled process on loopback TCP, beside restyle apply --mode live.
restyle_add_test(daemon_integration_test daemon/integration_test.cpp)
target_link_libraries(daemon_integration_test PRIVATE restyle::tools restyle_daemon)
target_compile_definitions(daemon_integration_test PRIVATE
  RESTYLED_BIN="$<TARGET_FILE:restyled>" RESTYLE_BIN="$<TARGET_FILE:restyle>")
add_dependencies(daemon_integration_test restyled restyle)
# restyled on tcmalloc (daemon/CMakeLists.txt), and its twin on glibc's heap.
if(RESTYLED_TCMALLOC)
  target_compile_definitions(daemon_integration_test PRIVATE RESTYLED_TCMALLOC=1
    RESTYLED_GLIBC_HEAP_BIN="$<TARGET_FILE:restyled_glibc_heap>")
  add_dependencies(daemon_integration_test restyled_glibc_heap)
else()
  target_compile_definitions(daemon_integration_test PRIVATE RESTYLED_TCMALLOC=0
    RESTYLED_GLIBC_HEAP_BIN="$<TARGET_FILE:restyled>")
endif()
# restyle-replay: play -> restyled -> record on loopback, native recordings, resampling, pacing.
restyle_add_test(replay_test replay/replay_test.cpp replay/replay_cli_test.cpp
  replay/recording_test.cpp replay/resample_test.cpp replay/frame_steps_test.cpp
  replay/syncer_test.cpp replay/control_client_test.cpp)
target_link_libraries(replay_test PRIVATE restyle::replay restyle::daemon restyle::tools)
# Scale-out: two daemons split the subjects by prefix (issue 5).
restyle_add_test(daemon_scale_out_test daemon/scale_out_test.cpp)
target_link_libraries(daemon_scale_out_test PRIVATE restyle_daemon)
# Reliability (issue 6): the hostile-input matrix, faults, the CURVE control
# socket, and the regressions the fuzzers found.
restyle_add_test(daemon_hostile_test daemon/hostile_test.cpp)
target_link_libraries(daemon_hostile_test PRIVATE restyle_daemon)
restyle_add_test(daemon_curve_test daemon/curve_test.cpp)
target_link_libraries(daemon_curve_test PRIVATE restyle_daemon restyle::replay spdlog::spdlog)
restyle_add_test(daemon_fault_test daemon/fault_test.cpp)
target_link_libraries(daemon_fault_test PRIVATE restyle_daemon restyle::replay spdlog::spdlog)
target_compile_definitions(daemon_fault_test PRIVATE RESTYLED_BIN="$<TARGET_FILE:restyled>"
  REPLAY_BIN="$<TARGET_FILE:restyle-replay>")
add_dependencies(daemon_fault_test restyled restyle-replay)
restyle_add_test(fuzz_regression_test reliability/fuzz_regression_test.cpp)
target_link_libraries(fuzz_regression_test PRIVATE restyle_daemon)

# Performance (issue 5): the daemon's read-ahead prefetches are in the machine
# code the compiler made (an optimiser once deleted them without a word).
add_test(NAME tools_prefetch_emitted_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/prefetch_emitted_test.sh $<TARGET_FILE:restyled>)
set_tests_properties(tools_prefetch_emitted_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
# ... and its getpid() is the one libzmq calls (daemon/pid_cache.cpp).
add_test(NAME tools_pid_cache_linked_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/pid_cache_linked_test.sh $<TARGET_FILE:restyled>)
set_tests_properties(tools_pid_cache_linked_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
