// miso::parallel_for (miso/parallel.hpp): a caller-participating, work-claiming pool.
#include "miso/parallel.hpp"

#include "host/core/free_cores.hpp"
#include "host/core/share_judge.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MISO_CPU_RELAX() _mm_pause()
#else
#define MISO_CPU_RELAX() std::this_thread::yield()
#endif

namespace miso {

namespace {

using Clock = std::chrono::steady_clock;

// How long a worker keeps polling for the next loop before it sleeps: a MISO step runs its loops
// back to back (a forward's products, rollouts, refinement), and a polling worker joins in ~1 µs
// instead of a wake-up. 200 µs outlasts a B = 1 cart-pole forward, the longest serial gap in its step.
constexpr auto kWorkerSpin = std::chrono::microseconds(200);
// How long the caller polls for the last started items before it yields its core to them.
constexpr auto kCallerSpin = std::chrono::microseconds(20);

struct Job {
  const std::function<void(int64_t)>* fn = nullptr;
  int64_t n = 0;
  int max_workers = 0;
  std::atomic<int64_t> next{0};      // the next unclaimed item
  std::atomic<int64_t> finished{0};  // items run (or skipped after a failure)
  std::atomic<int> joined{0};        // workers that took part
  std::atomic<bool> failed{false};
  std::mutex error_mutex;
  std::exception_ptr error;
};

thread_local bool t_inside_item = false;

// Claims and runs items until none is left; returns how many it claimed. Items after a failure are
// counted but not run.
int64_t run_items(Job& job) {
  const bool outer = t_inside_item;
  t_inside_item = true;
  int64_t claimed = 0;
  for (;; ++claimed) {
    const int64_t i = job.next.fetch_add(1, std::memory_order_relaxed);
    if (i >= job.n) break;
    if (!job.failed.load(std::memory_order_relaxed)) {
      try {
        (*job.fn)(i);
      } catch (...) {
        std::lock_guard<std::mutex> lk(job.error_mutex);
        if (!job.error) job.error = std::current_exception();
        job.failed.store(true, std::memory_order_relaxed);
      }
    }
    job.finished.fetch_add(1, std::memory_order_release);
  }
  t_inside_item = outer;
  return claimed;
}

class Pool {
 public:
  static Pool& instance() {
    static Pool* pool = new Pool;  // never destroyed: workers may still be asleep at exit
    return *pool;
  }

  // Whether sharing has lately lost to running alone (see judge): then every loop runs serially.
  bool backing_off() const {
    return Clock::now().time_since_epoch().count() < backoff_until_.load(std::memory_order_relaxed);
  }

  // Whether every worker is asleep, so that sharing costs a wake-up (kShareThresholdNs) rather than
  // a polling worker's ~1 µs (kSharePollingThresholdNs). A racy read is fine: it only sizes the bet.
  bool asleep() const {
    return workers_started_.load(std::memory_order_relaxed) == 0 || sleeping_.load(std::memory_order_relaxed) > 0;
  }

  // Runs items [first, n) of a loop (the caller has run the ones before); false if another loop
  // holds the pool.
  bool run(int64_t n, int64_t first, const std::function<void(int64_t)>& fn, int threads) {
    if (busy_.exchange(true, std::memory_order_acquire)) return false;
    auto job = std::make_shared<Job>();
    job->fn = &fn;
    job->n = n;
    job->max_workers = threads - 1;
    job->next.store(first, std::memory_order_relaxed);
    job->finished.store(first, std::memory_order_relaxed);
    bool woke = false;  // a worker had to be woken (so it may well come too late to help)
    {
      std::lock_guard<std::mutex> lk(mutex_);
      // A new worker starts from the generation before this loop's, so that it takes part in it.
      const uint64_t before = generation_.load(std::memory_order_relaxed);
      while (static_cast<int>(workers_.size()) < threads - 1) workers_.emplace_back([this, before] { work(before); });
      workers_started_.store(static_cast<int>(workers_.size()), std::memory_order_relaxed);
      job_ = job;
      generation_.fetch_add(1, std::memory_order_release);
      woke = sleeping_.load(std::memory_order_relaxed) > 0;
      if (woke) cv_.notify_all();
    }
    const auto t_start = Clock::now();
    const int64_t own = run_items(*job);
    const auto t0 = Clock::now();
    bool polling = true;
    for (unsigned spins = 1; job->finished.load(std::memory_order_acquire) < n; ++spins) {
      if (polling) {
        MISO_CPU_RELAX();
        if (spins % 64 == 0) polling = Clock::now() - t0 < kCallerSpin;  // the clock costs more than a pause
      } else {
        std::this_thread::yield();
      }
    }
    {
      std::lock_guard<std::mutex> lk(mutex_);
      job_.reset();
    }
    judge(n - first, own, woke, t0 - t_start, Clock::now() - t0);
    busy_.store(false, std::memory_order_release);
    if (job->error) std::rethrow_exception(job->error);
    return true;
  }

 private:
  // Pauses sharing when host/core/share_judge.hpp says the loop lost to running alone.
  void judge(int64_t items, int64_t own, bool woke, Clock::duration own_time, Clock::duration wait) {
    const Clock::duration pause = judge_.after_loop(items, own, woke, own_time, wait);
    if (pause > Clock::duration::zero())
      backoff_until_.store((Clock::now() + pause).time_since_epoch().count(), std::memory_order_relaxed);
  }

  void work(uint64_t seen) {
    for (;;) {
      const auto t0 = Clock::now();
      // Polls with sched_yield, not a busy pause: on a core it shares with the caller (a loaded
      // machine puts them together) it hands the core back at once instead of taking its slice.
      while (generation_.load(std::memory_order_acquire) == seen && Clock::now() - t0 < kWorkerSpin)
        std::this_thread::yield();
      std::shared_ptr<Job> job;
      {
        std::unique_lock<std::mutex> lk(mutex_);
        if (generation_.load(std::memory_order_relaxed) == seen) {
          sleeping_.fetch_add(1, std::memory_order_relaxed);
          cv_.wait(lk, [&] { return generation_.load(std::memory_order_relaxed) != seen; });
          sleeping_.fetch_sub(1, std::memory_order_relaxed);
        }
        seen = generation_.load(std::memory_order_relaxed);
        job = job_;
      }
      // A job that finished meanwhile has no items left: run_items returns at once.
      if (job && job->joined.fetch_add(1, std::memory_order_relaxed) < job->max_workers) run_items(*job);
    }
  }

  std::mutex mutex_;  // job_, workers_, sleeping_, and the wake-up
  std::condition_variable cv_;
  std::shared_ptr<Job> job_;
  std::atomic<uint64_t> generation_{0};
  std::atomic<bool> busy_{false};
  std::vector<std::thread> workers_;
  std::atomic<int> sleeping_{0};         // changed under mutex_; asleep() reads it without
  std::atomic<int> workers_started_{0};  // workers_.size(), for the same unlocked read
  std::atomic<Clock::rep> backoff_until_{0};
  host::ShareJudge judge_;  // only the caller holding busy_ touches it
};

}  // namespace

int parallel_threads() { return std::max(1, omp_get_max_threads()); }

namespace {
// MISO_LOAD_AWARE=0 in the environment starts with load sensing off.
std::atomic<bool> g_load_aware{[] {
  const char* v = std::getenv("MISO_LOAD_AWARE");
  return !(v && std::string(v) == "0");
}()};
}  // namespace

void set_load_aware(bool on) { g_load_aware.store(on, std::memory_order_relaxed); }
bool load_aware() { return g_load_aware.load(std::memory_order_relaxed); }

namespace {
// The threads a loop of n items gets: one when nested, backing off, or when the machine leaves this
// process less than a core per extra thread (host/core/free_cores.hpp).
int threads_for(int64_t n) {
  if (t_inside_item || omp_in_parallel() || n < 2 || Pool::instance().backing_off()) return 1;
  const int want = static_cast<int>(std::min<int64_t>(parallel_threads(), n));
  if (!load_aware()) return want;
  const int free = static_cast<int>(host::free_cores() + 0.25);  // a core counts when 3/4 of it is free
  return std::max(1, std::min(want, free));
}
}  // namespace

int parallel_threads_for(int64_t n) { return threads_for(n); }

void parallel_chunks(int64_t n, const std::function<void(int64_t)>& fn) {
  if (n <= 0) return;
  const int threads = threads_for(n);
  if (threads > 1 && Pool::instance().run(n, 0, fn, threads)) return;
  for (int64_t i = 0; i < n; ++i) fn(i);
}

void parallel_for(int64_t n, const std::function<void(int64_t)>& fn) {
  if (n <= 0) return;
  const int threads = threads_for(n);
  if (threads == 1) {
    for (int64_t i = 0; i < n; ++i) fn(i);
    return;
  }
  // The first item on the caller, timed: it decides whether the rest is worth sharing.
  const auto t0 = Clock::now();
  fn(0);
  const int64_t first_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t0).count();
  if (n == 1) return;
  Pool& pool = Pool::instance();
  const int64_t threshold = pool.asleep() ? kShareThresholdNs : kSharePollingThresholdNs;
  if (first_ns * (n - 1) >= threshold && pool.run(n, 1, fn, threads)) return;
  for (int64_t i = 1; i < n; ++i) fn(i);
}

}  // namespace miso
