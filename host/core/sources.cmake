# Sources of host/core (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/options.cpp ${CMAKE_CURRENT_LIST_DIR}/parallel.cpp ${CMAKE_CURRENT_LIST_DIR}/free_cores.cpp ${CMAKE_CURRENT_LIST_DIR}/solve.cpp
  ${CMAKE_CURRENT_LIST_DIR}/warm_start.cpp ${CMAKE_CURRENT_LIST_DIR}/task_registry.cpp)
