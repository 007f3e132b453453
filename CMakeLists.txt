# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.20)
project(restyle VERSION 0.1.0 LANGUAGES CXX)

option(RESTYLE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(RESTYLE_BUILD_BENCH "Build the Google Benchmark programs" OFF)
option(RESTYLE_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(RESTYLE_WERROR "Treat warnings as errors" OFF)
option(RESTYLE_BUILD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(RESTYLE_TCMALLOC "Link restyled with tcmalloc where it is found (libgoogle-perftools-dev)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(RestyleWarnings)

message(STATUS "restyle ${PROJECT_VERSION}: build type ${CMAKE_BUILD_TYPE}")
message(STATUS "  RESTYLE_BUILD_TESTS=${RESTYLE_BUILD_TESTS} RESTYLE_BUILD_BENCH=${RESTYLE_BUILD_BENCH}")
message(STATUS "  RESTYLE_SANITIZE=${RESTYLE_SANITIZE} RESTYLE_WERROR=${RESTYLE_WERROR}")

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Protobuf REQUIRED)
find_package(CLI11 REQUIRED)
find_package(cppzmq REQUIRED)
find_package(spdlog REQUIRED)

add_subdirectory(proto)
add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(replay)

# The loopback port picker that the tests and the load generator share: both
# start restyled on ports they chose (tests/support/loopback_port.hpp).
if(RESTYLE_BUILD_TESTS OR RESTYLE_BUILD_BENCH)
  add_library(restyle_loopback_port STATIC tests/support/loopback_port.cpp)
  target_include_directories(restyle_loopback_port PUBLIC ${PROJECT_SOURCE_DIR}/tests)
  restyle_target_defaults(restyle_loopback_port)
endif()

if(RESTYLE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

if(RESTYLE_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

if(RESTYLE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
