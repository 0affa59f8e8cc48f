# Sources of host/nn (listed explicitly).
