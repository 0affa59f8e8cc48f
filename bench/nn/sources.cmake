# Benchmarks of nn: list(APPEND MISO_BENCH_SOURCES ...).
