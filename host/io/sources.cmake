# Sources of host/io (listed explicitly).
