// How many cores the machine leaves this process, measured: (machine idle time + this process's own
// CPU time) / wall time over the last ~100 ms. miso::parallel_for (host/core/parallel.cpp) shares a
// loop only when a second core is actually free: under one busy process beside it on 2 cores a
// second thread gains at most a third (3 runnable threads share 2 cores) and lost 5-12% in practice
// (bench/results/2026-12-18_cpu_parallel_pool.md), so it runs on one.
#pragma once

namespace miso::host {

//! The cores free for this process (0 .. cores online), from the most recent window of at least
//! 100 ms (the first: 20 ms, and 1 until it closes); refreshed by whichever caller first finds the
//! window old (~20 µs, /proc/stat). Where /proc/stat cannot be read (not Linux) it returns a large
//! number: every loop may be shared.
double free_cores();

}  // namespace miso::host
