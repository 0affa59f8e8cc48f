# Sources of host/tasks (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/driving_scenario.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/sampling.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/builtin_tasks.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/reacher_mujoco.cpp)  # MuJoCo's parts only where it is found
