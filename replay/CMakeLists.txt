# SPDX-License-Identifier: MIT
# `restyle-replay`: play recordings into a stream, record streams to files (issue 4).
# A thin main over restyle_replay, so tests reach every behaviour without a process.
add_library(restyle_replay
  src/cli.cpp
  src/control_client.cpp
  src/curve_client.cpp
  src/player.cpp
  src/recorder.cpp
  src/repair.cpp
  src/syncer.cpp
  src/take.cpp
)
add_library(restyle::replay ALIAS restyle_replay)
target_include_directories(restyle_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(restyle_replay PUBLIC restyle::io PRIVATE CLI11::CLI11)
restyle_target_defaults(restyle_replay)

add_executable(restyle-replay main.cpp)
target_link_libraries(restyle-replay PRIVATE restyle::replay)
restyle_target_defaults(restyle-replay)
