# Sources of host/nn (listed explicitly).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/layers.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/transformer.cpp)
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/model_file.cpp)
