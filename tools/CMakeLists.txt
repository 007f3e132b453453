# SPDX-License-Identifier: MIT
# `restyle`, the offline CLI: a thin main over restyle_tools.
add_library(restyle_tools
  src/cli.cpp
  src/eval.cpp
  src/live_apply.cpp
)
add_library(restyle::tools ALIAS restyle_tools)
target_include_directories(restyle_tools PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(restyle_tools PUBLIC restyle::io PRIVATE CLI11::CLI11)
restyle_target_defaults(restyle_tools)

add_executable(restyle main.cpp)
target_link_libraries(restyle PRIVATE restyle::tools)
restyle_target_defaults(restyle)
