# Sanitizer and fuzzing builds (included from the top-level CMakeLists.txt before any target).
#   MISO_SANITIZE=address,undefined  the whole tree built with those sanitizers (CI's ASan/UBSan suite,
#                                    build-asan/); UBSan halts at the first finding
#                                    (-fno-sanitize-recover=all), so a finding fails its test.
#   MISO_FUZZ=ON (clang only)        the libFuzzer targets of tests/fuzz/, every library instrumented
#                                    for coverage (-fsanitize=fuzzer-no-link), with ASan + UBSan unless
#                                    MISO_SANITIZE names others.
# Both are CPU-only: the CUDA backend is not built (nvcc takes no -fsanitize; GPU code has
# compute-sanitizer instead).
set(MISO_SANITIZE "" CACHE STRING "Sanitizers for the whole build, e.g. address,undefined (empty: none)")
option(MISO_FUZZ "Build the libFuzzer targets under tests/fuzz (clang only; ASan + UBSan)" OFF)

set(MISO_SANITIZERS "${MISO_SANITIZE}")
if(MISO_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MISO_FUZZ=ON needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ "
                        "(Debian: apt-get install clang libclang-rt-dev libomp-dev)")
  endif()
  if(MISO_SANITIZERS STREQUAL "")
    set(MISO_SANITIZERS "address,undefined")
  endif()
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=fuzzer-no-link>)
endif()
if(NOT MISO_SANITIZERS STREQUAL "")
  if(MISO_CUDA STREQUAL "ON")
    message(FATAL_ERROR "MISO_SANITIZE / MISO_FUZZ build the CPU code only: use -DMISO_CUDA=OFF")
  endif()
  set(MISO_CUDA "OFF")  # AUTO would find nvcc: not in a sanitizer build
  # _GLIBCXX_ASSERTIONS: bounds-checked operator[] and friends in libstdc++ (cheap, catches reads past
  # a vector's size that stay inside its capacity, which ASan cannot see).
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=${MISO_SANITIZERS}> $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-sanitize-recover=all> $<$<COMPILE_LANGUAGE:CXX>:-D_GLIBCXX_ASSERTIONS>)
  add_link_options(-fsanitize=${MISO_SANITIZERS})
  message(STATUS "miso: sanitizers ${MISO_SANITIZERS} (MISO_FUZZ=${MISO_FUZZ})")
endif()
