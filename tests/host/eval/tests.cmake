# Tests of host/eval: miso_add_test(<name> <sources>).
