# Tests of host/tasks: miso_add_test(<name> <sources>).
