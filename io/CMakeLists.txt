# SPDX-License-Identifier: MIT
# Files, model files, protobuf <-> core, ZeroMQ transport.
add_library(restyle_io
  src/errors.cpp
  src/checksum.cpp
  src/model_file.cpp
  src/bvh.cpp
  src/stream.cpp
  src/recording.cpp
  src/frame_wire.cpp
  src/curve_keys.cpp
  src/zap.cpp
)
add_library(restyle::io ALIAS restyle_io)
target_include_directories(restyle_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)
target_link_libraries(restyle_io PUBLIC restyle::core restyle::proto cppzmq Threads::Threads)
restyle_target_defaults(restyle_io)
