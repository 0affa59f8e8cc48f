# Tests of host/solvers: miso_add_test(<name> <sources>).
