# Sources of host/planner (listed explicitly): the MISO step, miso/planner.hpp.
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/planner.cpp)
