# SPDX-License-Identifier: MIT
# `restyled`, the live filter service: a thin main over restyle_daemon.
add_library(restyle_daemon
  src/daemon.cpp
  src/heap_pages.cpp
  src/slab.cpp
  src/send_buffers.cpp
)
add_library(restyle::daemon ALIAS restyle_daemon)
target_include_directories(restyle_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(restyle_daemon PUBLIC restyle::io PRIVATE spdlog::spdlog)
restyle_target_defaults(restyle_daemon)

# restyled's getpid() (pid_cache.cpp), an object library: it must be linked
# into each executable that answers from memory (restyled, its test, the
# benchmark's forwarder-cached-pid), never into a shared library's users.
add_library(restyle_pid_cache OBJECT pid_cache.cpp)
restyle_target_defaults(restyle_pid_cache)

add_executable(restyled main.cpp)
target_link_libraries(restyled PRIVATE restyle::daemon restyle_pid_cache CLI11::CLI11 spdlog::spdlog)
restyle_target_defaults(restyled)
