# CEM (miso/solvers/cem.hpp): brute-force best sample, a textbook refit, NaN, determinism, options, the table.
miso_add_test(cem_test ${CMAKE_CURRENT_LIST_DIR}/cem_test.cpp)
