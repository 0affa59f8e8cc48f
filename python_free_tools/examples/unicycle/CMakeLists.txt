# Example task "unicycle": a task outside the built-ins, from one header to every subcommand.
# Builds inside the miso tree (add_subdirectory from python_free_tools/) or on its own against an
# installed miso:  cmake -S . -B build -DCMAKE_PREFIX_PATH=<miso prefix>  (find_package(miso)).
cmake_minimum_required(VERSION 3.24)  # $<LINK_LIBRARY:WHOLE_ARCHIVE,...>
if(NOT TARGET miso::miso)
  project(miso_unicycle LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  find_package(miso 0.1 REQUIRED)
  if(TARGET miso::cuda)  # a CUDA-enabled install: the task's GPU kernels are compiled here too
    if(NOT CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)  # H100/H200 (before any target: targets copy it when made)
    endif()
    enable_language(CUDA)
  endif()
  option(UNICYCLE_BUILD_TESTS "Build the example's tests" ON)
  if(UNICYCLE_BUILD_TESTS)
    enable_testing()
  endif()
else()
  set(UNICYCLE_BUILD_TESTS ${MISO_BUILD_TESTS})
endif()

# The task: its registration is the only source that instantiates miso's templates for it; where
# miso has its CUDA backend, unicycle_cuda.cu instantiates the GPU kernels as well.
add_library(unicycle_task STATIC register_unicycle.cpp)
target_include_directories(unicycle_task PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(unicycle_task PUBLIC miso::miso)
if(TARGET miso::cuda)
  target_sources(unicycle_task PRIVATE unicycle_cuda.cu)
  target_link_libraries(unicycle_task PUBLIC miso::cuda)
  target_compile_definitions(unicycle_task PUBLIC UNICYCLE_HAS_CUDA=1)
endif()

# `miso-unicycle`: the miso tool with the task registered (every subcommand accepts --task unicycle).
add_executable(miso-unicycle unicycle_main.cpp)
target_link_libraries(miso-unicycle PRIVATE unicycle_task "$<LINK_LIBRARY:WHOLE_ARCHIVE,miso::tool>")

if(UNICYCLE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  add_executable(unicycle_test unicycle_test.cpp)
  target_link_libraries(unicycle_test PRIVATE unicycle_task GTest::gtest GTest::gtest_main)
  add_test(NAME unicycle_test COMMAND unicycle_test)
  # datagen -> train -> eval at toy size, through the tool (CPU).
  add_test(NAME unicycle_pipeline COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pipeline_test.sh $<TARGET_FILE:miso-unicycle>
           ${CMAKE_CURRENT_BINARY_DIR}/pipeline)
endif()
