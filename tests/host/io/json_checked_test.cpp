// parse_json_strict (host/io/json_checked.hpp): every malformed document is a miso::Error naming the
// file, including the parser's errors that are not parse_error (found by tests/fuzz: a number past
// the double range, "1e999", escaped as nlohmann's out_of_range.406 from every loader).
#include <gtest/gtest.h>

#include <cstring>
#include <string>
#include <vector>

#include "host/io/json_checked.hpp"
#include "host/io/safetensors.hpp"
#include "miso/error.hpp"

namespace miso::io {
namespace {

std::string error_of(const std::string& text) {
  try {
    parse_json_strict(text, "doc.json");
  } catch (const Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("not a miso::Error: ") + e.what();
  }
  return "no error";
}

TEST(JsonStrict, ANumberPastTheDoubleRangeIsAMisoErrorNamingTheFile) {
  for (const char* text : {"1e999", "[-1e999]", "{\"a\": {\"b\": 12e30803}}", "-0.1e3080321868294174491"}) {
    const std::string e = error_of(text);
    EXPECT_EQ(e.rfind("doc.json: malformed JSON", 0), 0u) << text << " -> " << e;
  }
  EXPECT_EQ(error_of("1e308"), "no error");  // the largest doubles still read
  EXPECT_EQ(error_of("-1e-400"), "no error");  // underflow reads as -0
}

TEST(JsonStrict, ASafetensorsHeaderWithAnOverflowingNumberIsRefused) {
  const std::string h = R"({"t":{"dtype":"F32","shape":[1e999],"data_offsets":[0,0]}})";
  std::vector<uint8_t> file(8 + h.size());
  const uint64_t n = h.size();
  std::memcpy(file.data(), &n, 8);
  std::memcpy(file.data() + 8, h.data(), h.size());
  EXPECT_THROW(parse_safetensors(file, "x.safetensors"), Error);
}

}  // namespace
}  // namespace miso::io
