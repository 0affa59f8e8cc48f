# Tests of host/datagen: miso_add_test(<name> <sources>).
miso_add_test(datagen_test ${CMAKE_CURRENT_LIST_DIR}/datagen_test.cpp)
