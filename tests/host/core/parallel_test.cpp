// miso::parallel_for / parallel_chunks (miso/parallel.hpp): every item exactly once, whatever the
// threads and the load; errors come back; nesting and OpenMP regions run serially; a solve's bits
// do not depend on the thread count.
#include <gtest/gtest.h>
#include <omp.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>
#include <vector>

#include "host/core/free_cores.hpp"
#include "host/core/share_judge.hpp"
#include "miso/options.hpp"
#include "miso/parallel.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace {

// Sets the OpenMP thread count, and load sensing off (ctest -j runs other tests beside this one, so
// the machine's free cores are not this test's to know); restores both.
struct ThreadCount {
  int saved = omp_get_max_threads();
  bool saved_aware = miso::load_aware();
  explicit ThreadCount(int n) {
    omp_set_num_threads(n);
    miso::set_load_aware(false);
  }
  ~ThreadCount() {
    omp_set_num_threads(saved);
    miso::set_load_aware(saved_aware);
  }
};

// Busy work long enough that the loop is shared (the first item times it).
void spin_for(std::chrono::microseconds d) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < d) {
  }
}

TEST(ParallelFor, RunsEveryItemExactlyOnce) {
  ThreadCount threads(2);
  for (int64_t n : {0, 1, 2, 3, 17, 1000}) {
    for (bool chunks : {false, true}) {
      std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
      for (auto& h : hits) h = 0;
      auto item = [&](int64_t i) {
        spin_for(std::chrono::microseconds(20));
        hits[static_cast<size_t>(i)].fetch_add(1);
      };
      if (chunks) miso::parallel_chunks(n, item);
      else miso::parallel_for(n, item);
      for (int64_t i = 0; i < n; ++i) EXPECT_EQ(hits[static_cast<size_t>(i)].load(), 1) << "n " << n << " item " << i;
    }
  }
}

TEST(ParallelFor, SharesLongLoopsWithAWorker) {
  ThreadCount threads(2);
  // Shared loops can lose to a loaded machine and then run serially for a while (Pool::judge), so
  // this asks only that some loop of several is shared at all: 50 items of 200 µs each.
  bool shared = false;
  for (int attempt = 0; attempt < 5 && !shared; ++attempt) {
    const auto caller = std::this_thread::get_id();
    std::atomic<int> elsewhere{0};
    miso::parallel_for(50, [&](int64_t) {
      spin_for(std::chrono::microseconds(200));
      if (std::this_thread::get_id() != caller) elsewhere.fetch_add(1);
    });
    shared = elsewhere.load() > 0;
    if (!shared) std::this_thread::sleep_for(std::chrono::milliseconds(200));  // past any back-off
  }
  EXPECT_TRUE(shared) << "no item of five 10 ms loops ran on a pool worker";
}

TEST(ParallelFor, OneThreadRunsOnTheCaller) {
  ThreadCount threads(1);
  const auto caller = std::this_thread::get_id();
  int elsewhere = 0;
  miso::parallel_chunks(8, [&](int64_t) {
    spin_for(std::chrono::microseconds(100));
    if (std::this_thread::get_id() != caller) ++elsewhere;  // no race: one thread
  });
  EXPECT_EQ(elsewhere, 0);
  EXPECT_EQ(miso::parallel_threads(), 1);
}

TEST(ParallelFor, NestedLoopsAndOpenMpRegionsRunSerially) {
  ThreadCount threads(2);
  std::atomic<int> inner_elsewhere{0}, total{0};
  miso::parallel_chunks(4, [&](int64_t) {
    const auto me = std::this_thread::get_id();
    miso::parallel_chunks(4, [&](int64_t) {
      spin_for(std::chrono::microseconds(50));
      if (std::this_thread::get_id() != me) inner_elsewhere.fetch_add(1);
      total.fetch_add(1);
    });
  });
  EXPECT_EQ(total.load(), 16);
  EXPECT_EQ(inner_elsewhere.load(), 0) << "a nested loop left its item's thread";

  std::atomic<int> omp_elsewhere{0};
#pragma omp parallel num_threads(2)
  {
    const auto me = std::this_thread::get_id();
    miso::parallel_chunks(4, [&](int64_t) {
      if (std::this_thread::get_id() != me) omp_elsewhere.fetch_add(1);
    });
  }
  EXPECT_EQ(omp_elsewhere.load(), 0) << "a loop inside an OpenMP region left its thread";
}

TEST(ParallelFor, RethrowsTheFirstErrorAfterStartedItemsFinish) {
  ThreadCount threads(2);
  for (bool chunks : {false, true}) {
    std::atomic<int> running{0};
    auto item = [&](int64_t i) {
      running.fetch_add(1);
      spin_for(std::chrono::microseconds(100));
      running.fetch_sub(1);
      if (i == 3) throw std::runtime_error("item 3 failed");
    };
    try {
      if (chunks) miso::parallel_chunks(40, item);
      else miso::parallel_for(40, item);
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "item 3 failed");
    }
    EXPECT_EQ(running.load(), 0) << "an item still ran after the loop returned";
  }
}

TEST(ParallelFor, ConcurrentCallersEachGetEveryItem) {
  ThreadCount threads(2);
  constexpr int kCallers = 3, kItems = 64;
  std::vector<std::vector<int>> hits(kCallers, std::vector<int>(kItems, 0));
  std::vector<std::thread> callers;
  for (int c = 0; c < kCallers; ++c)
    callers.emplace_back([&, c] {
      for (int rep = 0; rep < 5; ++rep)
        miso::parallel_for(kItems, [&](int64_t i) {
          spin_for(std::chrono::microseconds(10));
          ++hits[c][static_cast<size_t>(i)];  // each item of one loop runs once: no race
        });
    });
  for (auto& t : callers) t.join();
  for (int c = 0; c < kCallers; ++c)
    for (int i = 0; i < kItems; ++i) EXPECT_EQ(hits[c][i], 5) << "caller " << c << " item " << i;
}

// The solve's candidates run on the pool: 1 and 2 threads, and a second run, give the same bits.
TEST(ParallelFor, SolveIsBitIdenticalOnOneAndTwoThreads) {
  for (const char* task : {"cartpole", "driving"}) {
    const auto sh = miso::task_shape(task);
    const int B = 6, K = 8;
    const auto pb = miso::sample_problems<float>(task, B, 99);
    std::vector<float> cand(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
    for (size_t i = 0; i < cand.size(); ++i) cand[i] = 0.2f * static_cast<float>((i * 7919) % 13) / 13.f - 0.1f;
    const auto opt = miso::online_preset(task, miso::default_optimizer(task));
    auto run = [&](int t) {
      ThreadCount threads(t);
      return miso::solve<float>(pb, cand.data(), K, opt, miso::Mode::Multiple);
    };
    const auto a = run(1), b = run(2), c = run(2);
    for (const auto* r : {&b, &c}) {
      ASSERT_EQ(a.controls.size(), r->controls.size());
      EXPECT_EQ(0, std::memcmp(a.controls.data(), r->controls.data(), a.controls.size() * sizeof(float))) << task;
      EXPECT_EQ(0, std::memcmp(a.cost.data(), r->cost.data(), a.cost.size() * sizeof(float))) << task;
      EXPECT_EQ(a.selected, r->selected) << task;
    }
  }
}

}  // namespace

namespace {

// The load sensor answers a number of cores in [0, cores online + rounding], never NaN, once its
// first window has closed (before that: 1).
TEST(FreeCores, IsAPlausibleCoreCount) {
  const double first = miso::host::free_cores();
  EXPECT_GE(first, 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  double latest = first;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(250)) latest = miso::host::free_cores();
  const double cores = static_cast<double>(std::thread::hardware_concurrency());
  EXPECT_TRUE(latest == latest) << "NaN";
  EXPECT_GE(latest, 0.0);
  EXPECT_LE(latest, cores + 0.5) << "more free cores than the machine has";
}

// The pool's decision to pause sharing (host/core/share_judge.hpp), fed measured-looking times: no
// clock is read, so these hold on any machine.
using std::chrono::microseconds;
using std::chrono::milliseconds;
using miso::host::ShareJudge;

TEST(ShareJudge, AWokenWorkerComingLateNeverPauses) {
  ShareJudge j;
  for (int i = 0; i < 100; ++i) EXPECT_EQ(j.after_loop(2, 1, true, microseconds(50), microseconds(500)), ShareJudge::Duration::zero());
}

TEST(ShareJudge, LateWorkersPauseOnlyOnceTheirLostTimeAddsUpToTheBudget) {
  ShareJudge j;
  // Each loop: the caller's item 50 µs, the wait 90 µs, so 40 µs lost per loop; 1 ms after 25 loops.
  for (int i = 1; i < 25; ++i) EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), microseconds(90)), ShareJudge::Duration::zero()) << i;
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), microseconds(90)), milliseconds(1));
  // A won loop (the wait within what the worker's item would have cost the caller) forgets the losses.
  for (int i = 1; i < 25; ++i) j.after_loop(2, 1, false, microseconds(50), microseconds(90));
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), microseconds(10)), ShareJudge::Duration::zero());
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), microseconds(90)), ShareJudge::Duration::zero());
}

TEST(ShareJudge, ADescheduledWorkerPausesAtOnceAndPausesDoubleTo128Ms) {
  ShareJudge j;
  // A worker that stopped mid-item for a 4 ms time slice.
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), milliseconds(4)), milliseconds(1));
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), milliseconds(4)), milliseconds(2));
  for (int i = 0; i < 10; ++i) j.after_loop(2, 1, false, microseconds(50), milliseconds(4));
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), milliseconds(4)), milliseconds(128));
  // Then one won loop starts over from 1 ms.
  EXPECT_EQ(j.after_loop(4, 2, false, microseconds(100), microseconds(20)), ShareJudge::Duration::zero());
  EXPECT_EQ(j.after_loop(2, 1, false, microseconds(50), milliseconds(4)), milliseconds(1));
}

TEST(ShareJudge, NoWorkerInALongLoopPausesAtOnceButAShortOneSaysNothing) {
  ShareJudge j;
  EXPECT_EQ(j.after_loop(8, 8, false, microseconds(60), microseconds(0)), ShareJudge::Duration::zero());
  EXPECT_EQ(j.after_loop(8, 8, false, microseconds(400), microseconds(0)), milliseconds(1));
  EXPECT_EQ(j.after_loop(8, 0, false, microseconds(0), microseconds(400)), ShareJudge::Duration::zero());  // caller ran none
}

}  // namespace
