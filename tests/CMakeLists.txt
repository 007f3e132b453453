# SPDX-License-Identifier: MIT
include(GoogleTest)

# Real-data tests read ../shared/data beside the checkout and skip when absent.
set(RESTYLE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The read-only shared folder")

add_library(restyle_test_support STATIC support/test_support.cpp)
target_include_directories(restyle_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(restyle_test_support PUBLIC restyle::core GTest::gtest)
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
restyle_add_test(daemon_test daemon/daemon_test.cpp)
target_link_libraries(daemon_test PRIVATE restyle_daemon)
restyle_add_test(core_segmentation_test core/segmentation_test.cpp core/score_test.cpp)

restyle_add_test(io_model_file_test io/model_file_test.cpp)
restyle_add_test(core_synth_test core/synth_test.cpp)
restyle_add_test(core_train_test core/train_test.cpp)
restyle_add_test(core_live_filter_test core/live_filter_test.cpp support/alloc_counter.cpp)
# Eigen checks its own heap use inside set_is_malloc_allowed(false) scopes.
target_compile_definitions(core_live_filter_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
restyle_add_test(tools_eval_test tools/eval_test.cpp)
target_link_libraries(tools_eval_test PRIVATE restyle::tools)
restyle_add_test(tools_cli_test tools/cli_test.cpp)
target_link_libraries(tools_cli_test PRIVATE restyle::tools)
