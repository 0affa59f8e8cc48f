# miso/solvers/ilqr.hpp: nuPlan fixture, LQR-vs-KKT, sampled driving problems, every built-in task.
miso_add_test(ilqr_test ${CMAKE_CURRENT_LIST_DIR}/ilqr_test.cpp)
# miso/solvers/ilqr_lanes.hpp and kernels/common/lanes.hpp: eight candidates per pass, each lane the float solve's bits.
miso_add_test(ilqr_lanes_test ${CMAKE_CURRENT_LIST_DIR}/ilqr_lanes_test.cpp)
