# Tests of host/planner: miso_add_test(<name> <sources>).
miso_add_test(planner_test ${CMAKE_CURRENT_LIST_DIR}/planner_test.cpp)
