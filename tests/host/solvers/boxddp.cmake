# miso/solvers/boxddp.hpp: fixture parity (cart-pole), LQR and box-QP vs dense solves, invariants.
miso_add_test(boxddp_test ${CMAKE_CURRENT_LIST_DIR}/boxddp_test.cpp)
