# SPDX-License-Identifier: MIT
add_library(restyle_io INTERFACE)
add_library(restyle::io ALIAS restyle_io)
target_link_libraries(restyle_io INTERFACE restyle::core)
