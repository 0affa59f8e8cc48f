# Sources of host/eval (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/environment.cpp ${CMAKE_CURRENT_LIST_DIR}/sequential.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/evaluate.cpp ${CMAKE_CURRENT_LIST_DIR}/initializers.cpp)
