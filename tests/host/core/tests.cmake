# Tests of host/core: miso_add_test(<name> <sources>).
miso_add_test(solve_test ${CMAKE_CURRENT_LIST_DIR}/solve_test.cpp)
include(${CMAKE_CURRENT_LIST_DIR}/philox.cmake OPTIONAL)
miso_add_test(parallel_test ${CMAKE_CURRENT_LIST_DIR}/parallel_test.cpp)
