// When the CPU pool (host/core/parallel.cpp) should stop sharing loops for a while: a pure decision
// over one shared loop's measured times, kept apart from the pool so that tests can feed it times.
//
// Sharing lost a loop if the caller waited longer for the workers' items than those items would
// have cost it alone (a worker descheduled mid-item on a loaded machine), or if no worker took an
// item at all in a loop long enough for a polling one to have joined (the workers get no core).
// A worker that comes late because it had to be woken says nothing about the load, and one that has
// just woken runs slowly for a while (its core's clock ramps up: a band of a B = 1 forward took twice
// the caller's for its first loops; pausing at the first such loss made a steady state of it, every
// pause ending with the worker asleep and slow again: bench/results/2026-12-18_cpu_forward_bands.md).
// So woken loops are not judged, and late workers pause sharing only once the time they lost adds
// up to kLossBudget; a loop no worker joined pauses at once. Pauses double from 1 ms to 128 ms while
// losses continue; a won loop resets both. Only the schedule depends on this, never a result.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>

namespace miso::host {

class ShareJudge {
 public:
  using Duration = std::chrono::steady_clock::duration;
  static constexpr auto kLossBudget = std::chrono::microseconds(1000);
  //! A loop no worker joined in less than this says nothing (a polling worker joins in ~1 µs).
  static constexpr auto kNoHelpIsLoad = std::chrono::microseconds(100);

  //! After a shared loop of `items`: the caller ran `own` of them in `own_time`, then waited `wait`
  //! for the workers' last ones; `woke`: a worker had to be woken for it. Returns how long to run
  //! loops serially from now (zero: keep sharing).
  Duration after_loop(int64_t items, int64_t own, bool woke, Duration own_time, Duration wait) {
    if (own <= 0 || woke) return Duration::zero();  // nothing to compare, or a wake-up to blame
    if (own >= items && own_time < kNoHelpIsLoad) return Duration::zero();
    const Duration alone = own_time / own * (items - own);  // what the workers' items cost the caller
    if (own < items && wait <= alone) {
      pauses_ = 0;
      lost_ = Duration::zero();
      return Duration::zero();
    }
    lost_ += own >= items ? Duration(kLossBudget) : wait - alone;
    if (lost_ < kLossBudget) return Duration::zero();
    lost_ = Duration::zero();
    pauses_ = std::min(pauses_ + 1, 8);
    return std::chrono::milliseconds(1) * (1 << (pauses_ - 1));
  }

 private:
  int pauses_ = 0;                     // consecutive pauses
  Duration lost_ = Duration::zero();  // lost to late workers since the last pause or won loop
};

}  // namespace miso::host
