// The library's one exception type: every invalid input, corrupt file or failed call throws
// miso::Error with a message that names the offending field or call.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace miso {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace detail {
template <class... Args>
std::string concat(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}
}  // namespace detail

}  // namespace miso

//! Throws miso::Error built from the streamed arguments when cond is false.
#define MISO_CHECK(cond, ...)                                           \
  do {                                                                  \
    if (!(cond)) throw ::miso::Error(::miso::detail::concat(__VA_ARGS__)); \
  } while (0)
