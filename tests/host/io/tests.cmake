# Tests of host/io: miso_add_test(<name> <sources>).
miso_add_test(problem_file_test ${CMAKE_CURRENT_LIST_DIR}/problem_file_test.cpp)
miso_add_test(io_safetensors_test ${CMAKE_CURRENT_LIST_DIR}/safetensors_test.cpp)
miso_add_test(io_dataset_test ${CMAKE_CURRENT_LIST_DIR}/dataset_test.cpp)
miso_add_test(io_atomic_file_test ${CMAKE_CURRENT_LIST_DIR}/atomic_file_test.cpp)
miso_add_test(io_json_checked_test ${CMAKE_CURRENT_LIST_DIR}/json_checked_test.cpp)
