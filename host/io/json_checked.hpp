// Strict reading of the JSON that miso files carry (problems documents, safetensors headers, model and
// checkpoint metadata): one document and nothing after it (a NUL byte ends nlohmann's input early, so
// anything behind one would be ignored), no key twice in one object (nlohmann keeps the last), and
// integers read whole and range-checked (get<int>() truncates 2^32 + 32 to 32).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace miso::io {

//! Parses text as one JSON document; throws miso::Error starting with `what` for malformed JSON (with
//! its byte offset), a NUL byte, or a key given twice in one object (naming the key).
nlohmann::json parse_json_strict(std::string_view text, const std::string& what);

//! j as an integer in [lo, hi]; throws miso::Error naming `what` when j is not an integer (a float,
//! a string, ...) or lies outside the range.
int64_t json_integer(const nlohmann::json& j, int64_t lo, int64_t hi, const std::string& what);
//! j[key] as an integer in [lo, hi] (missing key: an error naming it).
int64_t json_integer(const nlohmann::json& j, const char* key, int64_t lo, int64_t hi, const std::string& what);
//! A decimal integer string (optional '-', digits only, nothing else) in [lo, hi].
int64_t parse_integer(const std::string& s, int64_t lo, int64_t hi, const std::string& what);
//! A decimal unsigned integer string (digits only: no sign, no space) that fits 64 bits.
uint64_t parse_unsigned(const std::string& s, const std::string& what);

}  // namespace miso::io
