# Sources of host/io (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/atomic_file.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/problem_file.cpp ${CMAKE_CURRENT_LIST_DIR}/json_checked.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/safetensors.cpp ${CMAKE_CURRENT_LIST_DIR}/dataset.cpp)
