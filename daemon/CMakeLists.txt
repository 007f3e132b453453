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

# What restyled is made of, but for its allocator (below).
set(RESTYLED_PARTS restyle::daemon restyle_pid_cache CLI11::CLI11 spdlog::spdlog)
add_executable(restyled main.cpp)
target_link_libraries(restyled PRIVATE ${RESTYLED_PARTS})
restyle_target_defaults(restyled)

# restyled's allocator: tcmalloc where the build finds it. Each restyled
# frame is a 40-byte allocation on the daemon's thread (libzmq's reference
# count for the send buffer) freed on libzmq's I/O thread, and each input
# buffer the other way round: glibc's heap takes its lock for every one of
# them, tcmalloc's per-thread caches do not. Measured: 0.17 us less user CPU
# a frame on the daemon's thread, 0.1 us on the I/O thread
# (docs/BENCHMARKS.md, stop 27). Not under the sanitizers or the fuzzers,
# whose own allocators replace malloc.
set(RESTYLED_TCMALLOC OFF)
if(RESTYLE_TCMALLOC AND NOT RESTYLE_SANITIZE AND NOT RESTYLE_BUILD_FUZZ)
  find_library(RESTYLE_TCMALLOC_LIBRARY NAMES tcmalloc_minimal)
  if(RESTYLE_TCMALLOC_LIBRARY)
    # Nothing in restyled calls it by name: kept by --no-as-needed.
    target_link_libraries(restyled PRIVATE
      "-Wl,--push-state,--no-as-needed" ${RESTYLE_TCMALLOC_LIBRARY} "-Wl,--pop-state")
    set(RESTYLED_TCMALLOC ON)
  else()
    message(WARNING "tcmalloc_minimal not found (Debian: libgoogle-perftools-dev): restyled "
                    "uses glibc's malloc, about 0.3 us more CPU a frame (docs/BENCHMARKS.md)")
  endif()
endif()
set(RESTYLED_TCMALLOC ${RESTYLED_TCMALLOC} CACHE INTERNAL "restyled is linked with tcmalloc")
if(RESTYLED_TCMALLOC AND RESTYLE_BUILD_TESTS)
  # The same program on glibc's heap, for the tests of that heap's huge
  # pages (tests/daemon/integration_test.cpp): a build without tcmalloc
  # ships it as restyled.
  add_executable(restyled_glibc_heap main.cpp)
  target_link_libraries(restyled_glibc_heap PRIVATE ${RESTYLED_PARTS})
  restyle_target_defaults(restyled_glibc_heap)
endif()
if(RESTYLED_TCMALLOC)
  message(STATUS "  restyled's allocator: tcmalloc (${RESTYLE_TCMALLOC_LIBRARY})")
else()
  message(STATUS "  restyled's allocator: glibc's malloc")
endif()
