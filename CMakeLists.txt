# miso: learning multiple initial solutions for trajectory optimization (C++17 / CUDA).
# Layering is structural: kernels/ (problem math, g++ and nvcc) <- host/ (CPU engine) <- cuda/, bench/, tools.
cmake_minimum_required(VERSION 3.20)
project(miso VERSION 0.1.0 LANGUAGES CXX)

set(MISO_CUDA "AUTO" CACHE STRING "Build the CUDA backend: AUTO (wherever nvcc exists), ON, OFF")
set_property(CACHE MISO_CUDA PROPERTY STRINGS AUTO ON OFF)
option(MISO_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MISO_BUILD_BENCH "Build the Google Benchmark programs" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
include(GNUInstallDirs)

# Include roots are links named after the layer, so "#include "kernels/..."" works from above while
# host/ code cannot reach "cuda/..." (no include root exposes it).
set(MISO_INCLUDE_ROOTS ${CMAKE_BINARY_DIR}/include_roots)
foreach(layer kernels host cuda)
  file(MAKE_DIRECTORY ${MISO_INCLUDE_ROOTS}/${layer})
  file(CREATE_LINK ${CMAKE_SOURCE_DIR}/${layer} ${MISO_INCLUDE_ROOTS}/${layer}/${layer} SYMBOLIC)
endforeach()

add_subdirectory(kernels)
add_subdirectory(host)

set(MISO_WITH_CUDA OFF)
if(MISO_CUDA STREQUAL "ON" OR MISO_CUDA STREQUAL "AUTO")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(MISO_WITH_CUDA ON)
  elseif(MISO_CUDA STREQUAL "ON")
    message(FATAL_ERROR "MISO_CUDA=ON but no CUDA compiler was found (set CMAKE_CUDA_COMPILER or put nvcc on PATH)")
  endif()
endif()
if(MISO_WITH_CUDA)
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES 90)   # H100/H200; one architecture keeps CI's 2-core compile short
  endif()
  enable_language(CUDA)                # only here: a CPU-only configure never looks for nvcc
  add_subdirectory(cuda)
endif()
message(STATUS "miso: CUDA backend ${MISO_WITH_CUDA} (MISO_CUDA=${MISO_CUDA})")

if(MISO_BUILD_TESTS)
  enable_testing()  # before python_free_tools/: its examples/ add their own tests
endif()
add_subdirectory(python_free_tools)
if(MISO_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(MISO_BUILD_BENCH)
  add_subdirectory(bench)
endif()
include(host/cmake/install.cmake)
