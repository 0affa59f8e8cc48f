// Runs a function in a child process whose address space is capped (setrlimit RLIMIT_AS), so a test
// can check that a loader refuses a file whose metadata asks for gigabytes without the test itself
// allocating them. Under AddressSanitizer (which reserves terabytes of shadow memory) the cap is left
// off; the child then still reports what happened.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <exception>
#include <functional>
#include <new>
#include <string>

#include "miso/error.hpp"

namespace miso::test {

#if defined(__SANITIZE_ADDRESS__)
#define MISO_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MISO_TEST_ASAN 1
#endif
#endif

//! What fn did in the child: "error: <miso::Error message>", "bad_alloc", "exception: <what>",
//! "returned" (no exception), or "died" (a signal, e.g. the kernel's OOM killer).
inline std::string run_with_memory_cap(const std::function<void()>& fn, size_t cap_bytes = size_t(1) << 30) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid < 0) return "fork failed";
  if (pid == 0) {
    ::close(fds[0]);
#if !defined(MISO_TEST_ASAN)
    struct rlimit lim;
    lim.rlim_cur = lim.rlim_max = cap_bytes;
    ::setrlimit(RLIMIT_AS, &lim);
#else
    (void)cap_bytes;
#endif
    std::string what;
    try {
      fn();
      what = "returned";
    } catch (const ::miso::Error& e) {
      what = std::string("error: ") + e.what();
    } catch (const std::bad_alloc&) {
      what = "bad_alloc";
    } catch (const std::exception& e) {
      what = std::string("exception: ") + e.what();
    }
    size_t off = 0;
    while (off < what.size()) {
      const ssize_t n = ::write(fds[1], what.data() + off, what.size() - off);
      if (n <= 0) break;
      off += static_cast<size_t>(n);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) out.append(buf, static_cast<size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (!WIFEXITED(status)) return "died (signal " + std::to_string(WIFSIGNALED(status) ? WTERMSIG(status) : 0) + ")";
  return out;
}

}  // namespace miso::test
