# SPDX-License-Identifier: MIT
# Protobuf messages: the style library file (stream messages join later, same package).
add_library(restyle_proto STATIC
  restyle/library.proto
  restyle/stream.proto
)
add_library(restyle::proto ALIAS restyle_proto)

# protoc runs with -I pointing at this folder, so restyle/library.proto becomes
# ${CMAKE_CURRENT_BINARY_DIR}/restyle/library.pb.h, included as "restyle/library.pb.h".
protobuf_generate(TARGET restyle_proto LANGUAGE cpp)

target_include_directories(restyle_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(restyle_proto PUBLIC protobuf::libprotobuf)
target_compile_features(restyle_proto PUBLIC cxx_std_17)
# Position-independent so that the messages can also go into a shared library
# or a Python extension later without a second build of the generated code.
set_target_properties(restyle_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# No restyle_target_defaults here: its warnings would fire on protoc's output,
# which is not ours to fix.
