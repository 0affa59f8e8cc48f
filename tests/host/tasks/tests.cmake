# Tests of host/tasks: miso_add_test(<name> <sources>).
miso_add_test(driving_scenario_test ${CMAKE_CURRENT_LIST_DIR}/driving_scenario_test.cpp)
miso_add_test(tasks_test ${CMAKE_CURRENT_LIST_DIR}/tasks_test.cpp)
# The analytic reacher against MuJoCo itself; without MuJoCo the test skips and says so.
miso_add_test(reacher_mujoco_test ${CMAKE_CURRENT_LIST_DIR}/reacher_mujoco_test.cpp)
if(MISO_WITH_MUJOCO)
  target_link_libraries(reacher_mujoco_test PRIVATE mujoco::mujoco)
  target_compile_definitions(reacher_mujoco_test PRIVATE MISO_HAVE_MUJOCO=1)
endif()
