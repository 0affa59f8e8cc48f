# The portable engine and CPU backend (Eigen/OpenMP). Sources are listed per module in
# <module>/sources.cmake, explicitly (no GLOB).
set(MISO_HOST_SOURCES)
foreach(module core tasks solvers nn io eval)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${module}/sources.cmake)
endforeach()

add_library(miso_host STATIC ${MISO_HOST_SOURCES})
target_include_directories(miso_host
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${MISO_INCLUDE_ROOTS}/host>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(miso_host PROPERTIES EXPORT_NAME miso)
add_library(miso::miso ALIAS miso_host)
target_link_libraries(miso_host PUBLIC miso_kernels Eigen3::Eigen OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_compile_options(miso_host PRIVATE -Wall -Wextra)
# Bit-for-bit determinism and CPU/GPU agreement: no fast-math contractions on the host.
target_compile_options(miso_host PUBLIC -ffp-contract=off)
include(${CMAKE_CURRENT_SOURCE_DIR}/dist/sources.cmake)  # miso_dist (MPI/NCCL) stands on miso_host
