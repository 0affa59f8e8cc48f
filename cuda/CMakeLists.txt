# The GPU backend. Only configured when the CUDA language is enabled (see the top-level CMakeLists.txt).
find_package(CUDAToolkit REQUIRED)
set(MISO_CUDA_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/device_info.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/batch/batch_ops.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/fused_forward.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/candidates.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_toy.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_cartpole.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_reacher.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_driving.cu)
add_library(miso_cuda STATIC ${MISO_CUDA_SOURCES})
target_include_directories(miso_cuda PUBLIC ${MISO_INCLUDE_ROOTS}/cuda)
target_link_libraries(miso_cuda PUBLIC miso_host CUDA::cudart)
target_compile_definitions(miso_cuda PUBLIC MISO_HAS_CUDA=1)
target_compile_options(miso_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -fmad=false -Xptxas=-warn-spills>)
set_target_properties(miso_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON)
