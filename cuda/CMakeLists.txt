# The GPU backend. Only configured when the CUDA language is enabled (see the top-level CMakeLists.txt).
find_package(CUDAToolkit REQUIRED)
set(MISO_CUDA_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/batch/batch_ops.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/fused_forward.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/candidates.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/planner/device_step.cu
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
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_linear.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_layernorm.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_attention.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_pointwise.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_dropout.cu
  ${CMAKE_CURRENT_SOURCE_DIR}/nn/train_adamw.cu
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

# The NCCL gradient sum of data-parallel training over MPI ranks (make_nccl_allreduce, declared in
# host/dist/allreduce.hpp): dist/nccl_allreduce.cpp, compiled by g++ against CUDA's runtime API and
# NCCL headers (no kernels) into miso_dist, where MPI, nccl.h and libnccl are found. Without it
# miso_dist keeps its stub (host/dist/allreduce.cpp), which says so.
set(MISO_WITH_NCCL OFF)
if(MISO_WITH_MPI)
  find_path(MISO_NCCL_INCLUDE_DIR nccl.h HINTS ${CUDAToolkit_INCLUDE_DIRS} ${CUDAToolkit_LIBRARY_ROOT}/include)
  find_library(MISO_NCCL_LIBRARY nccl HINTS ${CUDAToolkit_LIBRARY_DIR} ${CUDAToolkit_LIBRARY_ROOT}/lib
               ${CUDAToolkit_LIBRARY_ROOT}/lib64)
  if(MISO_NCCL_INCLUDE_DIR AND MISO_NCCL_LIBRARY)
    set(MISO_WITH_NCCL ON)
  endif()
endif()
if(MISO_WITH_NCCL)
  target_sources(miso_dist PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/dist/nccl_allreduce.cpp)
  target_include_directories(miso_dist PRIVATE ${MISO_NCCL_INCLUDE_DIR})
  target_link_libraries(miso_dist PUBLIC CUDA::cudart ${MISO_NCCL_LIBRARY})
  target_compile_definitions(miso_dist PUBLIC MISO_HAVE_NCCL=1)
endif()
message(STATUS "miso: NCCL gradient sum ${MISO_WITH_NCCL}")
