# Sources of host/tasks (listed explicitly).
