# SPDX-License-Identifier: MIT
# `restyled`, the live filter service: a thin main over restyle_daemon.
add_library(restyle_daemon
  src/daemon.cpp
  src/curve.cpp
  src/heap_pages.cpp
  src/slab.cpp
)
add_library(restyle::daemon ALIAS restyle_daemon)
target_include_directories(restyle_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(restyle_daemon PUBLIC restyle::io PRIVATE spdlog::spdlog)
restyle_target_defaults(restyle_daemon)

add_executable(restyled main.cpp pid_cache.cpp)
target_link_libraries(restyled PRIVATE restyle::daemon CLI11::CLI11 spdlog::spdlog)
restyle_target_defaults(restyled)
