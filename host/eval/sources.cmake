# Sources of host/eval (listed explicitly).
