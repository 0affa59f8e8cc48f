# Tests of host/nn: miso_add_test(<name> <sources>).
