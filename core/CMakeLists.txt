# SPDX-License-Identifier: MIT
# The method, pure: Eigen only. No sockets, files, clocks or threads.
add_library(restyle_core
  src/angles.cpp
  src/kinematics.cpp
  src/live_filter.cpp
  src/resample.cpp
  src/restyle.cpp
  src/score.cpp
  src/segmentation.cpp
  src/skeleton.cpp
  src/style_model.cpp
  src/synth.cpp
  src/train.cpp
  src/warp.cpp
)
add_library(restyle::core ALIAS restyle_core)
target_include_directories(restyle_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(restyle_core PUBLIC Eigen3::Eigen)
restyle_target_defaults(restyle_core)
