# SPDX-License-Identifier: MIT
# One place for warnings and sanitizers, applied per target.
function(restyle_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow)
  if(RESTYLE_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(RESTYLE_SANITIZE)
    # -fno-sanitize-recover: undefined behaviour aborts (and so fails a test)
    # instead of printing a line and carrying on. Link flags too, so that every
    # executable gets the ASan and UBSan runtimes.
    target_compile_options(${target} PUBLIC -fsanitize=address,undefined
                           -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(${target} PUBLIC -fsanitize=address,undefined -fno-sanitize-recover=all)
  endif()
  if(RESTYLE_BUILD_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    # Coverage for libFuzzer in every library; the fuzz targets add the
    # fuzzer's main themselves (fuzz/CMakeLists.txt).
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()
