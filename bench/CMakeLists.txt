# Google Benchmark programs, BM_<backend>_<op>; recorded runs live in bench/results/.
find_package(benchmark REQUIRED)
set(MISO_BENCH_SOURCES)
foreach(module solvers nn miso_step)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${module}/sources.cmake)
endforeach()
if(MISO_BENCH_SOURCES)
  add_executable(miso_bench ${MISO_BENCH_SOURCES})
  target_link_libraries(miso_bench PRIVATE miso_host benchmark::benchmark benchmark::benchmark_main)
  # The MISO step benchmark loads the bundled trained models.
  target_compile_definitions(miso_bench PRIVATE MISO_BUNDLED_MODELS_DIR="${CMAKE_SOURCE_DIR}/python_free_tools/models")
endif()
include(${CMAKE_CURRENT_SOURCE_DIR}/cuda/bench.cmake)
