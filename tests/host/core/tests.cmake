# Tests of host/core: miso_add_test(<name> <sources>).
