# GPU tests (cuda/): each skips when no GPU is visible, and fails for real otherwise. CI builds them.
miso_add_test(cuda_solvers_test ${CMAKE_CURRENT_LIST_DIR}/solvers_test.cpp)
target_link_libraries(cuda_solvers_test PRIVATE miso_cuda)
miso_add_test(cuda_fused_forward_test ${CMAKE_CURRENT_LIST_DIR}/fused_forward_test.cpp)
target_link_libraries(cuda_fused_forward_test PRIVATE miso_cuda)
miso_add_test(cuda_batch_ops_test ${CMAKE_CURRENT_LIST_DIR}/batch_ops_test.cpp)
target_link_libraries(cuda_batch_ops_test PRIVATE miso_cuda)
# Host only (no GPU needed): the device box-DDP code compiled for the host vs the CPU reference.
miso_add_test(cuda_boxddp_port_test ${CMAKE_CURRENT_LIST_DIR}/boxddp_port_test.cpp)
target_link_libraries(cuda_boxddp_port_test PRIVATE miso_cuda)
# GPU training: layers, losses and the whole training step against the CPU trainer.
miso_add_test(cuda_train_layers_test ${CMAKE_CURRENT_LIST_DIR}/train_layers_test.cpp)
target_link_libraries(cuda_train_layers_test PRIVATE miso_cuda_train)
miso_add_test(cuda_loss_test ${CMAKE_CURRENT_LIST_DIR}/loss_test.cpp)
target_link_libraries(cuda_loss_test PRIVATE miso_cuda_train)
miso_add_test(cuda_train_test ${CMAKE_CURRENT_LIST_DIR}/train_test.cpp)
target_link_libraries(cuda_train_test PRIVATE miso_cuda_train)
# CEM on the GPU (cuda/solvers/cem.cuh) against the CPU reference; the dispatch's loud errors (no GPU needed).
miso_add_test(cuda_cem_test ${CMAKE_CURRENT_LIST_DIR}/cem_test.cpp)
target_link_libraries(cuda_cem_test PRIVATE miso_cuda)
# The MISO step on the GPU (cuda/planner/device_step.cu) against the CPU planner.
miso_add_test(cuda_planner_test ${CMAKE_CURRENT_LIST_DIR}/planner_cuda_test.cpp)
target_link_libraries(cuda_planner_test PRIVATE miso_cuda)
# MPPI block per candidate (cuda/solvers/mppi_block.cuh: many samples, few candidates) against the CPU reference.
miso_add_test(cuda_mppi_block_test ${CMAKE_CURRENT_LIST_DIR}/mppi_block_test.cpp)
target_link_libraries(cuda_mppi_block_test PRIVATE miso_cuda)
