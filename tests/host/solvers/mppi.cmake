# MPPI (miso/solvers/mppi.hpp, spec/reference.md §7.2): included by tests.cmake when present.
miso_add_test(mppi_test ${CMAKE_CURRENT_LIST_DIR}/mppi_test.cpp)
