# Fuzzing (tests/fuzz/README.md). The entry functions (entries.cpp) are one library used by
#  - the libFuzzer targets fuzz_<target> (MISO_FUZZ=ON, clang; ASan + UBSan), and
#  - miso_fuzz_replay in an ordinary build, which ctest runs over each target's seed corpus (every
#    seed must be accepted) and every recorded find (regressions/<target>/), so a fixed find stays
#    fixed under plain g++ too.
set(MISO_FUZZ_TARGETS safetensors model dataset checkpoint problems)
add_library(miso_fuzz_entries STATIC ${CMAKE_CURRENT_SOURCE_DIR}/entries.cpp)
target_include_directories(miso_fuzz_entries PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(miso_fuzz_entries PUBLIC miso_host)
target_compile_options(miso_fuzz_entries PRIVATE -Wall -Wextra)

# The generated seeds (make_corpus.sh runs it; CI regenerates the checkpoint seeds so that they
# always match the trainer's current format).
add_executable(miso_fuzz_seeds ${CMAKE_CURRENT_SOURCE_DIR}/make_seeds.cpp)
target_link_libraries(miso_fuzz_seeds PRIVATE miso_fuzz_entries)

if(MISO_FUZZ)
  foreach(t ${MISO_FUZZ_TARGETS})
    add_executable(fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_target.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE MISO_FUZZ_TARGET="${t}")
    target_link_libraries(fuzz_${t} PRIVATE miso_fuzz_entries)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    list(APPEND MISO_FUZZ_BINARIES fuzz_${t})
  endforeach()
  add_custom_target(fuzz_all DEPENDS ${MISO_FUZZ_BINARIES} miso_fuzz_seeds)
elseif(MISO_BUILD_TESTS)
  add_executable(miso_fuzz_replay ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
  target_link_libraries(miso_fuzz_replay PRIVATE miso_fuzz_entries)
  foreach(t ${MISO_FUZZ_TARGETS})
    add_test(NAME fuzz_replay_${t} COMMAND miso_fuzz_replay ${t} --accept ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t}
             --any ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${t})
    set_tests_properties(fuzz_replay_${t} PROPERTIES LABELS fuzz TIMEOUT 300 ENVIRONMENT OMP_NUM_THREADS=1)
  endforeach()
endif()
