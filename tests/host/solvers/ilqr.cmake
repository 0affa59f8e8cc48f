# miso/solvers/ilqr.hpp: nuPlan fixture, LQR-vs-KKT, sampled driving problems, every built-in task.
miso_add_test(ilqr_test ${CMAKE_CURRENT_LIST_DIR}/ilqr_test.cpp)
