# Example task "mppi_generic_cartpole": MPPI-Generic's cart-pole swing-up (../shared/spec/
# mppi_generic_cartpole.md) as a user task, its closed loop (`mppi-generic-cartpole`), its tests and
# its MPPI benchmark (BM_cpu_ / BM_cuda_mppi_generic_cartpole). Builds inside the miso tree
# (add_subdirectory from python_free_tools/) or on its own against an installed miso, as
# examples/unicycle/ does:  cmake -S . -B build -DCMAKE_PREFIX_PATH=<miso prefix>.
cmake_minimum_required(VERSION 3.24)
if(NOT TARGET miso::miso)
  project(miso_mppi_generic_cartpole LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  find_package(miso 0.1 REQUIRED)
  if(TARGET miso::cuda)  # a CUDA-enabled install: the task's GPU kernels are compiled here too
    if(NOT CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)  # H100/H200 (before any target: targets copy it when made)
    endif()
    enable_language(CUDA)
  endif()
  option(MPPI_GENERIC_CARTPOLE_BUILD_TESTS "Build the example's tests" ON)
  option(MPPI_GENERIC_CARTPOLE_BUILD_BENCH "Build the example's benchmark (Google Benchmark)" ON)
  if(MPPI_GENERIC_CARTPOLE_BUILD_TESTS)
    enable_testing()
  endif()
else()
  set(MPPI_GENERIC_CARTPOLE_BUILD_TESTS ${MISO_BUILD_TESTS})
  set(MPPI_GENERIC_CARTPOLE_BUILD_BENCH ${MISO_BUILD_BENCH})
endif()

# The task: its registration is the only source that instantiates miso's templates for it; where
# miso has its CUDA backend, mppi_generic_cartpole_cuda.cu instantiates the GPU kernels as well.
add_library(mppi_generic_cartpole_task STATIC register_mppi_generic_cartpole.cpp)
target_include_directories(mppi_generic_cartpole_task PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mppi_generic_cartpole_task PUBLIC miso::miso)
if(TARGET miso::cuda)
  target_sources(mppi_generic_cartpole_task PRIVATE mppi_generic_cartpole_cuda.cu)
  target_link_libraries(mppi_generic_cartpole_task PUBLIC miso::cuda)
  target_compile_definitions(mppi_generic_cartpole_task PUBLIC MPPI_GENERIC_CARTPOLE_HAS_CUDA=1)
endif()

# `mppi-generic-cartpole`: the spec's closed loop (--steps, --samples, --backend cpu|cuda).
add_executable(mppi-generic-cartpole mppi_generic_cartpole_main.cpp)
target_link_libraries(mppi-generic-cartpole PRIVATE mppi_generic_cartpole_task)

if(MPPI_GENERIC_CARTPOLE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  add_executable(mppi_generic_cartpole_test mppi_generic_cartpole_test.cpp)
  target_link_libraries(mppi_generic_cartpole_test PRIVATE mppi_generic_cartpole_task GTest::gtest GTest::gtest_main)
  add_test(NAME mppi_generic_cartpole_test COMMAND mppi_generic_cartpole_test)
  # The closed loop, short (the spec's 5 000 steps x 2 048 samples x H 100 are ~1e9 sample-steps):
  # 50 steps on the CPU must run and keep the state finite.
  add_test(NAME mppi_generic_cartpole_closed_loop COMMAND mppi-generic-cartpole --steps 50 --print-every 25)
endif()

# The benchmark (its own program: bench/'s miso_bench does not link the example's task, and the
# example also builds outside the miso tree), wherever Google Benchmark is installed.
if(MPPI_GENERIC_CARTPOLE_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_executable(mppi_generic_cartpole_bench mppi_generic_cartpole_bench.cpp)
    target_link_libraries(mppi_generic_cartpole_bench PRIVATE mppi_generic_cartpole_task benchmark::benchmark)
  else()
    message(STATUS "mppi_generic_cartpole: Google Benchmark not found, no mppi_generic_cartpole_bench")
  endif()
endif()
