# Tests of host/io: miso_add_test(<name> <sources>).
