# Tests of host/tasks: miso_add_test(<name> <sources>).
miso_add_test(driving_scenario_test ${CMAKE_CURRENT_LIST_DIR}/driving_scenario_test.cpp)
miso_add_test(tasks_test ${CMAKE_CURRENT_LIST_DIR}/tasks_test.cpp)
