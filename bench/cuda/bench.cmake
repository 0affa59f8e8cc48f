# GPU benchmarks (bench/cuda/): a separate program, built wherever miso_cuda is (CI compiles it).
if(TARGET miso_cuda)
  add_executable(miso_bench_cuda ${CMAKE_CURRENT_LIST_DIR}/cuda_bench.cpp ${CMAKE_CURRENT_LIST_DIR}/batch_bench.cpp
                 ${CMAKE_CURRENT_LIST_DIR}/train_bench.cpp)
  target_link_libraries(miso_bench_cuda PRIVATE miso_cuda benchmark::benchmark)
endif()
