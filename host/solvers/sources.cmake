# Sources of host/solvers (listed explicitly).
