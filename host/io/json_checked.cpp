// See json_checked.hpp.
#include "host/io/json_checked.hpp"

#include <cstring>
#include <set>
#include <vector>

#include "miso/error.hpp"

namespace miso::io {

using nlohmann::json;

namespace {
// Thrown from the parser callback, so that it is told apart from nlohmann's own errors.
struct DuplicateKey {
  std::string key;
};
}  // namespace

json parse_json_strict(std::string_view text, const std::string& what) {
  const void* nul = std::memchr(text.data(), '\0', text.size());
  MISO_CHECK(nul == nullptr, what, ": malformed JSON: a NUL byte at byte ",
             static_cast<const char*>(nul) - text.data(), " (nothing may follow the document)");
  std::vector<std::set<std::string>> keys;  // the keys seen in each open object
  const json::parser_callback_t check = [&keys](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start: keys.emplace_back(); break;
      case json::parse_event_t::object_end: keys.pop_back(); break;
      case json::parse_event_t::key:
        if (!keys.back().insert(parsed.get<std::string>()).second) throw DuplicateKey{parsed.get<std::string>()};
        break;
      default: break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), check);
  } catch (const DuplicateKey& d) {
    throw Error(what + ": malformed JSON: the key \"" + d.key + "\" appears twice in one object");
  } catch (const json::parse_error& e) {
    throw Error(what + ": malformed JSON at byte " + std::to_string(e.byte) + ": " + e.what());
  } catch (const json::exception& e) {
    // The parser's other errors: a number past the double range ("1e999") is out_of_range.406.
    throw Error(what + ": malformed JSON: " + e.what());
  }
}

int64_t json_integer(const json& j, int64_t lo, int64_t hi, const std::string& what) {
  MISO_CHECK(j.is_number_integer(), what, " must be an integer (got ", j.dump(), ")");
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    MISO_CHECK(hi >= 0 && u <= static_cast<uint64_t>(hi) && static_cast<int64_t>(u) >= lo, what, " = ", u,
               " is outside [", lo, ", ", hi, "]");
    return static_cast<int64_t>(u);
  }
  const int64_t v = j.get<int64_t>();
  MISO_CHECK(v >= lo && v <= hi, what, " = ", v, " is outside [", lo, ", ", hi, "]");
  return v;
}

int64_t json_integer(const json& j, const char* key, int64_t lo, int64_t hi, const std::string& what) {
  MISO_CHECK(j.is_object() && j.contains(key), what, " is missing");
  return json_integer(j.at(key), lo, hi, what);
}

uint64_t parse_unsigned(const std::string& s, const std::string& what) {
  MISO_CHECK(!s.empty() && s.size() <= 20, what, " must be a non-negative integer (got '", s, "')");
  uint64_t v = 0;
  for (char c : s) {
    MISO_CHECK(c >= '0' && c <= '9', what, " must be a non-negative integer (got '", s, "')");
    const uint64_t d = static_cast<uint64_t>(c - '0');
    MISO_CHECK(v <= (UINT64_MAX - d) / 10, what, " = ", s, " does not fit 64 bits");
    v = v * 10 + d;
  }
  return v;
}

int64_t parse_integer(const std::string& s, int64_t lo, int64_t hi, const std::string& what) {
  const bool neg = !s.empty() && s[0] == '-';
  const std::string digits = neg ? s.substr(1) : s;
  MISO_CHECK(!digits.empty() && digits.find_first_not_of("0123456789") == std::string::npos, what,
             " must be an integer (got '", s, "')");
  const uint64_t u = parse_unsigned(digits, what);
  const uint64_t bound = neg ? static_cast<uint64_t>(-(lo + 1)) + 1 : static_cast<uint64_t>(hi < 0 ? 0 : hi);
  MISO_CHECK(neg ? (lo < 0 && u <= bound) : (hi >= 0 && u <= bound), what, " = ", s, " is outside [", lo, ", ", hi, "]");
  const int64_t v = neg ? static_cast<int64_t>(0 - u) : static_cast<int64_t>(u);
  MISO_CHECK(v >= lo && v <= hi, what, " = ", s, " is outside [", lo, ", ", hi, "]");
  return v;
}

}  // namespace miso::io
