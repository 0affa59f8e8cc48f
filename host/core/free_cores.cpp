// miso::host::free_cores (host/core/free_cores.hpp).
#include "host/core/free_cores.hpp"

#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>

namespace miso::host {

namespace {

constexpr auto kWindow = std::chrono::milliseconds(100);
// The first window is short, and until it closes the answer is one core: a short-lived process on
// a loaded machine must not share its first loops blind (they stalled a 100 ms benchmark 2x).
constexpr auto kFirstWindow = std::chrono::milliseconds(20);

// Idle + iowait of all cores, in seconds, from /proc/stat's first line; < 0 if unreadable.
double machine_idle_seconds() {
  std::FILE* f = std::fopen("/proc/stat", "r");
  if (!f) return -1;
  unsigned long long user = 0, nice = 0, sys = 0, idle = 0, iowait = 0;
  const int got = std::fscanf(f, "cpu %llu %llu %llu %llu %llu", &user, &nice, &sys, &idle, &iowait);
  std::fclose(f);
  static const long ticks = sysconf(_SC_CLK_TCK);
  if (got != 5 || ticks <= 0) return -1;
  return static_cast<double>(idle + iowait) / static_cast<double>(ticks);
}

double process_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Sample {
  std::chrono::steady_clock::time_point at;
  double idle = 0, own = 0;
};

}  // namespace

double free_cores() {
  using Clock = std::chrono::steady_clock;
  static std::mutex mutex;
  static Sample last;
  static std::atomic<double> cached{1.0};  // until the first window closes
  static std::atomic<bool> unreadable{false};
  if (unreadable.load(std::memory_order_relaxed)) return 1e9;
  static std::atomic<Clock::rep> next_at{0};
  const auto now = Clock::now();
  if (now.time_since_epoch().count() < next_at.load(std::memory_order_relaxed)) return cached.load(std::memory_order_relaxed);
  std::unique_lock<std::mutex> lk(mutex, std::try_to_lock);
  if (!lk.owns_lock()) return cached.load(std::memory_order_relaxed);  // another caller is refreshing
  const Sample s{now, machine_idle_seconds(), process_cpu_seconds()};
  if (s.idle < 0) {
    unreadable.store(true, std::memory_order_relaxed);
    return 1e9;
  }
  if (last.at != Clock::time_point{}) {
    const double wall = std::chrono::duration<double>(s.at - last.at).count();
    if (wall > 0) cached.store((s.idle - last.idle + s.own - last.own) / wall, std::memory_order_relaxed);
  }
  const bool first = last.at == Clock::time_point{};
  last = s;
  next_at.store((now + (first ? kFirstWindow : kWindow)).time_since_epoch().count(), std::memory_order_relaxed);
  return cached.load(std::memory_order_relaxed);
}

}  // namespace miso::host
