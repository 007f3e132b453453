# SPDX-License-Identifier: MIT
# One place for warnings and sanitizers, applied per target.
function(restyle_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
  if(RESTYLE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(RESTYLE_SANITIZE)
    target_compile_options(${target} PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined)
  endif()
endfunction()
