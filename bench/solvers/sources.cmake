# Benchmarks of solvers: list(APPEND MISO_BENCH_SOURCES ...).
