# Benchmarks of solvers: list(APPEND MISO_BENCH_SOURCES ...).
list(APPEND MISO_BENCH_SOURCES ${CMAKE_CURRENT_LIST_DIR}/solve_bench.cpp)
