# Tests of host/solvers: one file per optimizer, each adding its own executable.
foreach(solver boxddp ilqr mppi cem)
  include(${CMAKE_CURRENT_LIST_DIR}/${solver}.cmake OPTIONAL)
endforeach()
