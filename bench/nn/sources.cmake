# Benchmarks of nn: list(APPEND MISO_BENCH_SOURCES ...).
list(APPEND MISO_BENCH_SOURCES ${CMAKE_CURRENT_LIST_DIR}/transformer_bench.cpp)
