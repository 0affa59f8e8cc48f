# The GPU backend. Only configured when the CUDA language is enabled (see the top-level CMakeLists.txt).
find_package(CUDAToolkit REQUIRED)
set(MISO_CUDA_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/batch/batch_ops.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/fused_forward.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/candidates.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_toy.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_cartpole.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_reacher.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/solvers/solve_driving.cu)
# Training and large-batch inference on the GPU: cuBLAS GEMMs plus the layer, loss and optimizer kernels
# (cuda/nn/train_*.h, loss.h). Its own library so that its tests build without the solver kernels;
# miso_cuda links it (register_backend() registers its per-task loss kernels and the GPU trainer).
add_library(miso_cuda_train STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/device_info.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_layers.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/loss.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/loss_builtin.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/transformer_train.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_device.cu)
target_include_directories(miso_cuda_train PUBLIC $<BUILD_INTERFACE:${MISO_INCLUDE_ROOTS}/cuda> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(miso_cuda_train PUBLIC miso_host CUDA::cudart CUDA::cublas)
target_compile_definitions(miso_cuda_train PUBLIC MISO_HAS_CUDA=1)
target_compile_options(miso_cuda_train PUBLIC $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -fmad=false>
  PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-Xptxas=-warn-spills>)
set_target_properties(miso_cuda_train PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON EXPORT_NAME cuda_train)
add_library(miso::cuda_train ALIAS miso_cuda_train)

add_library(miso_cuda STATIC ${MISO_CUDA_SOURCES})
target_include_directories(miso_cuda PUBLIC $<BUILD_INTERFACE:${MISO_INCLUDE_ROOTS}/cuda> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(miso_cuda PUBLIC miso_cuda_train miso_host CUDA::cudart)
target_compile_definitions(miso_cuda PUBLIC MISO_HAS_CUDA=1)
# PUBLIC: a user's .cu that instantiates the kernels for its task (cuda/register_task.cuh) needs the same
# flags (-fmad=false keeps the GPU's float arithmetic that of the CPU reference).
target_compile_options(miso_cuda PUBLIC $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -fmad=false>
  PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-Xptxas=-warn-spills>)
set_target_properties(miso_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF POSITION_INDEPENDENT_CODE ON)
set_target_properties(miso_cuda PROPERTIES EXPORT_NAME cuda)
add_library(miso::cuda ALIAS miso_cuda)
