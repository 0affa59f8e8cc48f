// A progress line for long work (rollouts, data generation, training): count, percentage, elapsed
// time and ETA on stderr; redrawn in place on a terminal, one line per 5% otherwise (logs, CI).
#pragma once

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>
#include <unistd.h>

namespace miso {

class Progress {
 public:
  Progress(std::string label, long long total, bool enabled = true)
      : label_(std::move(label)), total_(total), enabled_(enabled), tty_(::isatty(2) != 0),
        start_(std::chrono::steady_clock::now()) {}
  //! Thread-safe: counts n more units done.
  void tick(long long n = 1) {
    if (!enabled_) return;
    std::lock_guard<std::mutex> lock(mu_);
    done_ += n;
    const long long step = total_ >= 20 ? total_ / 20 : 1;
    if (!tty_ && done_ < total_ && done_ / step == (done_ - n) / step) return;
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double eta = done_ > 0 ? s * double(total_ - done_) / double(done_) : 0.0;
    std::fprintf(stderr, "%s%s: %lld/%lld (%.0f%%), %.1f s elapsed, ETA %.1f s%s", tty_ ? "\r" : "", label_.c_str(),
                 done_, total_, 100.0 * double(done_) / double(total_ > 0 ? total_ : 1), s, eta,
                 tty_ && done_ < total_ ? "" : "\n");
    std::fflush(stderr);
  }

 private:
  std::string label_;
  long long total_, done_ = 0;
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_;
  std::mutex mu_;
};

}  // namespace miso
