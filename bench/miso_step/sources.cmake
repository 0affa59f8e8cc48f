# The full MISO step (inference + solves + selection): list(APPEND MISO_BENCH_SOURCES ...).
list(APPEND MISO_BENCH_SOURCES ${CMAKE_CURRENT_LIST_DIR}/miso_step_bench.cpp)
