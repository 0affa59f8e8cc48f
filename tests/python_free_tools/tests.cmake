# Tests of the `miso` tool, run as the built binary.
miso_add_test(cli_test ${CMAKE_CURRENT_LIST_DIR}/cli_test.cpp)
target_compile_definitions(cli_test PRIVATE MISO_BIN="$<TARGET_FILE:miso>")
add_dependencies(cli_test miso)
