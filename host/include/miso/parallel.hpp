// The CPU backend's parallel loop over independent items (candidates of a solve, column blocks of a
// product): a persistent pool that never makes two threads slower than one.
//
// Why not `#pragma omp parallel for`: every OpenMP region ends in a team barrier, so on a loaded
// machine one descheduled team thread holds the whole step for a scheduler time slice (measured on
// the 2-core VM beside one busy process: cart-pole B = 1, K = 32 took 810 µs on 2 threads vs
// 259 µs on 1; bench/results/2026-12-18_cpu_omp_wait_policy.md). Here the calling thread works
// too and waits only for items a worker has actually started: a worker the OS has not scheduled
// claims nothing and delays nothing. Work that is too small to share (the remaining items would take
// less than kShareThresholdNs on the caller alone, timed on the first item; kSharePollingThresholdNs
// while a worker is still polling) never wakes a worker.
//
// Results never depend on the threads: items are independent and each is run exactly once, by
// whichever thread claims it.
#pragma once

#include <cstdint>
#include <functional>

namespace miso {

//! Below this much remaining work (ns, the first item's time x the items left) the caller runs the
//! loop alone: waking a sleeping worker costs ~10-60 µs on the 2-core VM (futex wake-up to first
//! claim), so sharing less than this cannot win. bench/results/2026-12-18_cpu_parallel_pool.md.
inline constexpr int64_t kShareThresholdNs = 60000;
//! The same while a worker is still polling after the previous loop (it joins in about a microsecond).
inline constexpr int64_t kSharePollingThresholdNs = 8000;

//! Threads parallel_for uses: omp_get_max_threads() (OMP_NUM_THREADS, omp_set_num_threads), so the
//! one setting users already know governs both the pool and the OpenMP loops elsewhere.
int parallel_threads();

/*! Load sensing (on by default; MISO_LOAD_AWARE=0 in the environment turns it off at start): a loop
 is shared only while the machine leaves this process a free core per extra thread, measured over
 the last 100 ms (machine idle time + this process's CPU time, /proc/stat), so that on a loaded
 machine the second thread cannot make a step slower than one thread would. Off: parallel_threads()
 are used whatever the load (a dedicated machine; tests of the pool itself). */
void set_load_aware(bool on);
bool load_aware();

/*! Runs fn(i) once for every i in [0, n), on the calling thread and up to parallel_threads() - 1
 pool workers. Serial when n < 2, one thread is configured, the call is nested (inside a pool item
 or an active OpenMP region) or another thread's loop holds the pool, the work is below
 kShareThresholdNs, or (load_aware()) the machine has no free core for a second thread. The first exception an item throws is rethrown here after every started item
 has finished (the remaining items are skipped). */
void parallel_for(int64_t n, const std::function<void(int64_t)>& fn);

/*! The threads a parallel_chunks loop of n chunks would run on if it started now: 1 when nested,
 backing off, or (load_aware()) the machine has no free core for a second thread. For work that is
 shaped by it (a forward in row bands costs more than one band when run serially); a loop started
 later may still get fewer. */
int parallel_threads_for(int64_t n);

/*! parallel_for for n chunks the caller has already judged worth sharing (a product's row blocks,
 an ensemble's members): shared from the first chunk, with no timing. Serial in the same cases
 otherwise. */
void parallel_chunks(int64_t n, const std::function<void(int64_t)>& fn);

}  // namespace miso
