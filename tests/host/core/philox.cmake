# Philox4x32-10 and its normals (kernels/common/philox.hpp): known answers and moments.
# Guarded so that including it from more than one place defines the target once.
if(NOT TARGET philox_test)
  miso_add_test(philox_test ${CMAKE_CURRENT_LIST_DIR}/philox_test.cpp)
endif()
