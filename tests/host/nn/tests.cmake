# Tests of host/nn: miso_add_test(<name> <sources>).
miso_add_test(nn_layers_test ${CMAKE_CURRENT_LIST_DIR}/layers_test.cpp)
miso_add_test(nn_transformer_test ${CMAKE_CURRENT_LIST_DIR}/transformer_test.cpp)
miso_add_test(nn_model_file_test ${CMAKE_CURRENT_LIST_DIR}/model_file_test.cpp)
miso_add_test(nn_losses_test ${CMAKE_CURRENT_LIST_DIR}/losses_test.cpp)
miso_add_test(nn_trainer_test ${CMAKE_CURRENT_LIST_DIR}/trainer_test.cpp)
miso_add_test(nn_toy_test ${CMAKE_CURRENT_LIST_DIR}/toy_test.cpp)
miso_add_test(nn_predictor_test ${CMAKE_CURRENT_LIST_DIR}/predictor_test.cpp)
# The commands, run as the built `miso` binary.
miso_add_test(nn_cli_test ${CMAKE_CURRENT_LIST_DIR}/cli_test.cpp)
target_compile_definitions(nn_cli_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>")
add_dependencies(nn_cli_test miso)
miso_add_test(nn_batch_invariance_test ${CMAKE_CURRENT_LIST_DIR}/batch_invariance_test.cpp)
miso_add_test(nn_cpu_kernels_test ${CMAKE_CURRENT_LIST_DIR}/cpu_kernels_test.cpp)
