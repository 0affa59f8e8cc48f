# host/dist: running miso over MPI ranks (sharded datagen and eval, data-parallel training) as its own
# library, miso_dist, so that miso_host stays free of MPI and CUDA. Without MPI it builds as one rank
# (no MISO_HAVE_MPI). The NCCL gradient sum is GPU code: cuda/CMakeLists.txt adds it to miso_dist
# (cuda/dist/) where the CUDA backend is built and MPI, nccl.h and libnccl are found, defining
# MISO_HAVE_NCCL; elsewhere allreduce.cpp's make_nccl_allreduce says it is missing.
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

set_target_properties(miso_dist PROPERTIES EXPORT_NAME dist)
