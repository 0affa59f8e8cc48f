# Sources of host/datagen (listed explicitly): training data, warm-start closed-loop episodes
# relabelled by the oracle (miso/datagen.hpp).
list(APPEND MISO_HOST_SOURCES ${CMAKE_CURRENT_LIST_DIR}/datagen.cpp)
