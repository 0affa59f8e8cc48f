# Tests of host/dist. dist_test (one process, always built): shard planning, the eval merge, and the
# dropout masks of a batch slice.
# With MPI, the mpirun tests: dist_mpi_test (collectives, data-parallel training on 2 ranks vs 1) and
# dist_mpi_cli (mpirun -np 2 `miso datagen|eval|train` against one process, byte for byte, and a
# failing rank). Without MPI they are registered DISABLED, so ctest lists them as not run.
miso_add_test(dist_test ${CMAKE_CURRENT_LIST_DIR}/shard_test.cpp ${CMAKE_CURRENT_LIST_DIR}/eval_merge_test.cpp
              ${CMAKE_CURRENT_LIST_DIR}/slice_test.cpp)
target_link_libraries(dist_test PRIVATE miso_dist)
target_compile_definitions(dist_test PRIVATE MISO_BUNDLED_MODELS_DIR="${CMAKE_SOURCE_DIR}/python_free_tools/models")

set(MISO_MPI_TESTS dist_mpi_test dist_mpi_cli)
if(MISO_WITH_MPI)
  add_executable(dist_mpi_test ${CMAKE_CURRENT_LIST_DIR}/mpi_test.cpp)  # its own main: MPI_Init first
  target_include_directories(dist_mpi_test PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_link_libraries(dist_mpi_test PRIVATE miso_dist GTest::gtest)
  # --oversubscribe: CI has 2 cores; --bind-to none: each rank's OpenMP threads may use any core.
  set(MISO_MPIRUN ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} 2 --oversubscribe --bind-to none ${MPIEXEC_PREFLAGS})
  add_test(NAME dist_mpi_test COMMAND ${MISO_MPIRUN} $<TARGET_FILE:dist_mpi_test> ${MPIEXEC_POSTFLAGS})
  add_test(NAME dist_mpi_cli COMMAND ${CMAKE_COMMAND} -DMISO=$<TARGET_FILE:miso> "-DMPIRUN=${MPIEXEC_EXECUTABLE};--oversubscribe;--bind-to;none"
           -DWORK=${CMAKE_CURRENT_BINARY_DIR}/dist_mpi_cli -P ${CMAKE_CURRENT_LIST_DIR}/mpi_cli_test.cmake)
  add_dependencies(dist_mpi_test miso)  # building the mpirun tests builds the tool dist_mpi_cli runs
  # CI runs as root, which OpenMPI refuses unless told; a rank waiting in a collective yields its core
  # instead of spinning, and each rank runs one OpenMP thread (2 ranks on a 2-core machine).
  set_tests_properties(${MISO_MPI_TESTS} PROPERTIES LABELS mpi TIMEOUT 900
                       ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_mpi_yield_when_idle=1;OMP_NUM_THREADS=1")
else()
  message(STATUS "miso: no MPI (MISO_MPI=${MISO_MPI}): the mpirun tests ${MISO_MPI_TESTS} are registered DISABLED")
  foreach(t ${MISO_MPI_TESTS})
    add_test(NAME ${t} COMMAND ${CMAKE_COMMAND} -E false)
    set_tests_properties(${t} PROPERTIES DISABLED TRUE)
  endforeach()
endif()
