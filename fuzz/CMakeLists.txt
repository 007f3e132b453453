# SPDX-License-Identifier: MIT
# libFuzzer targets (issue 6), built by scripts/fuzz into build-fuzz/ with
# clang-14: -DCMAKE_CXX_COMPILER=clang++-14 -DRESTYLE_BUILD_FUZZ=ON
# -DRESTYLE_SANITIZE=ON. Every library then carries coverage instrumentation
# (-fsanitize=fuzzer-no-link, cmake/RestyleWarnings.cmake) and ASan + UBSan.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "RESTYLE_BUILD_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
endif()
if(NOT RESTYLE_SANITIZE)
  message(FATAL_ERROR "RESTYLE_BUILD_FUZZ needs RESTYLE_SANITIZE=ON (the fuzzers run under ASan and UBSan)")
endif()

add_library(restyle_fuzz_support STATIC fuzz_support.cpp)
target_include_directories(restyle_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(restyle_fuzz_support PUBLIC restyle::daemon restyle::io PRIVATE spdlog::spdlog)
restyle_target_defaults(restyle_fuzz_support)

# restyle_add_fuzzer(name source): a libFuzzer executable.
function(restyle_add_fuzzer name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE restyle_fuzz_support)
  restyle_target_defaults(${name})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

restyle_add_fuzzer(fuzz_bvh fuzz_bvh.cpp)
restyle_add_fuzzer(fuzz_stream fuzz_stream.cpp)
restyle_add_fuzzer(fuzz_library fuzz_library.cpp)
restyle_add_fuzzer(fuzz_control fuzz_control.cpp)
restyle_add_fuzzer(fuzz_recording fuzz_recording.cpp)
restyle_add_fuzzer(fuzz_frame_wire fuzz_frame_wire.cpp)

# The seed corpora, written at fuzz time from the real takes and the walker.
add_executable(restyle_fuzz_seeds make_seeds.cpp)
target_link_libraries(restyle_fuzz_seeds PRIVATE restyle_fuzz_support)
restyle_target_defaults(restyle_fuzz_seeds)
