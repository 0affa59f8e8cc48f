# host/dist: running miso over MPI ranks (sharded datagen and eval, data-parallel training) as its own
# library, miso_dist, so that miso_host stays free of MPI and CUDA. Without MPI it builds as one rank
# (no MISO_HAVE_MPI); the NCCL gradient sum is compiled where CUDA's nccl.h and libnccl are found
# (and MISO_CUDA is not OFF), defining MISO_HAVE_NCCL.
add_library(miso_dist STATIC
  ${CMAKE_CURRENT_LIST_DIR}/communicator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/shard.cpp
  ${CMAKE_CURRENT_LIST_DIR}/allreduce.cpp
  ${CMAKE_CURRENT_LIST_DIR}/datagen_dist.cpp
  ${CMAKE_CURRENT_LIST_DIR}/eval_dist.cpp)
target_link_libraries(miso_dist PUBLIC miso_host)
target_compile_options(miso_dist PRIVATE -Wall -Wextra)
if(MISO_WITH_MPI)
  target_link_libraries(miso_dist PUBLIC MPI::MPI_CXX)
  target_compile_definitions(miso_dist PUBLIC MISO_HAVE_MPI=1 PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)  # the C API only
endif()

set(MISO_WITH_NCCL OFF)
if(MISO_WITH_MPI AND NOT MISO_CUDA STREQUAL "OFF")
  find_package(CUDAToolkit QUIET)
  if(CUDAToolkit_FOUND)
    find_path(MISO_NCCL_INCLUDE_DIR nccl.h HINTS ${CUDAToolkit_INCLUDE_DIRS} ${CUDAToolkit_LIBRARY_ROOT}/include)
    find_library(MISO_NCCL_LIBRARY nccl HINTS ${CUDAToolkit_LIBRARY_DIR} ${CUDAToolkit_LIBRARY_ROOT}/lib
                 ${CUDAToolkit_LIBRARY_ROOT}/lib64)
    if(MISO_NCCL_INCLUDE_DIR AND MISO_NCCL_LIBRARY)
      set(MISO_WITH_NCCL ON)
    endif()
  endif()
endif()
if(MISO_WITH_NCCL)
  target_sources(miso_dist PRIVATE ${CMAKE_CURRENT_LIST_DIR}/nccl_allreduce.cpp)
  target_include_directories(miso_dist PRIVATE ${MISO_NCCL_INCLUDE_DIR})
  target_link_libraries(miso_dist PUBLIC CUDA::cudart ${MISO_NCCL_LIBRARY})
  target_compile_definitions(miso_dist PUBLIC MISO_HAVE_NCCL=1)
endif()
message(STATUS "miso: NCCL gradient sum ${MISO_WITH_NCCL}")
set_target_properties(miso_dist PROPERTIES EXPORT_NAME dist)
