# Sources of host/io (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/atomic_file.cpp)
