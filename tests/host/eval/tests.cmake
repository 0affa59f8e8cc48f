# Tests of host/eval: miso_add_test(<name> <sources>).
miso_add_test(sequential_test ${CMAKE_CURRENT_LIST_DIR}/sequential_test.cpp)
miso_add_test(evaluate_test ${CMAKE_CURRENT_LIST_DIR}/evaluate_test.cpp)
miso_add_test(initializer_test ${CMAKE_CURRENT_LIST_DIR}/initializer_test.cpp)
