// safetensors reader/writer: round trips, the fixtures' headers, and refusal of broken files.
#include "host/io/safetensors.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <fstream>

#include "common/fixtures.hpp"
#include "miso/error.hpp"

namespace miso::io {
namespace {

std::string tmp_path(const std::string& name) { return ::testing::TempDir() + "/st_" + std::to_string(::getpid()) + "_" + name; }

SafeTensors sample() {
  SafeTensors st;
  const float a[6] = {1, 2, 3, 4, 5, -0.f};
  const double b[2] = {3.141592653589793, -1e-300};
  const int64_t c[3] = {-1, 0, 1ll << 40};
  st.add_f32("a.weight", {2, 3}, a);
  st.add_f64("b", {2}, b);
  st.add_i64("c", {3}, c);
  st.add_f32("empty", {0, 4}, nullptr);
  st.metadata["format"] = "test";
  st.metadata["json"] = "{\"x\": [1, 2]}";
  return st;
}

void write_bytes(const std::string& path, const std::vector<uint8_t>& b) {
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

TEST(Safetensors, RoundTripsBitExactly) {
  const SafeTensors st = sample();
  const std::string p = tmp_path("rt.safetensors");
  write_safetensors(p, st);
  const SafeTensors back = read_safetensors(p);
  ASSERT_EQ(back.tensors.size(), st.tensors.size());
  for (size_t i = 0; i < st.tensors.size(); ++i) {
    EXPECT_EQ(back.tensors[i].name, st.tensors[i].name);
    EXPECT_EQ(back.tensors[i].dtype, st.tensors[i].dtype);
    EXPECT_EQ(back.tensors[i].shape, st.tensors[i].shape);
    EXPECT_EQ(back.tensors[i].bytes, st.tensors[i].bytes);
  }
  EXPECT_EQ(back.metadata, st.metadata);
  EXPECT_EQ(serialize_safetensors(back), serialize_safetensors(st));
  const auto bytes = serialize_safetensors(st);
  uint64_t hlen;
  std::memcpy(&hlen, bytes.data(), 8);
  EXPECT_EQ((8 + hlen) % 8, 0u);  // data aligned to 8 bytes
  EXPECT_EQ(back.f64("b")[1], -1e-300);
  EXPECT_EQ(back.i64("c", {3})[2], 1ll << 40);
  std::ifstream tmp(p + ".tmp." + std::to_string(::getpid()));
  EXPECT_FALSE(tmp.good());  // the temp file was renamed away
}

TEST(Safetensors, ReadsTheReferenceFixtureHeaders) {
  const SafeTensors st = read_safetensors(test::fixture_path("transformer_driving_K4.safetensors"));
  EXPECT_EQ(st.metadata.at("task"), "driving");
  EXPECT_EQ(st.get("transformer.src_enc.weight").shape, (std::vector<int64_t>{64, 7}));
  EXPECT_EQ(st.get("dec.bias").shape, (std::vector<int64_t>{8}));
  EXPECT_EQ(st.tensors.size(), 3u + 4 * 6 + 3);
}

TEST(Safetensors, TypedAccessChecksDtypeAndShape) {
  const SafeTensors st = sample();
  EXPECT_THROW(st.f64("a.weight"), Error);
  EXPECT_THROW(st.f32("a.weight", {3, 2}), Error);
  EXPECT_THROW(st.get("nope"), Error);
  EXPECT_EQ(st.f32("a.weight", {2, 3}).size(), 6u);
  EXPECT_EQ(st.as_f64("a.weight")[4], 5.0);
  try {
    st.f32("a.weight", {3, 2});
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("a.weight"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("[2, 3]"), std::string::npos);
  }
}

TEST(Safetensors, RefusesTruncatedAndCorruptFiles) {
  const auto good = serialize_safetensors(sample());
  // Every truncation is refused.
  for (size_t n : {size_t(0), size_t(4), size_t(8), size_t(20), good.size() - 1, good.size() - 8}) {
    std::vector<uint8_t> b(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n));
    EXPECT_THROW(parse_safetensors(b, "t"), Error) << "truncated to " << n;
  }
  // Trailing garbage.
  auto longer = good;
  longer.push_back(0);
  EXPECT_THROW(parse_safetensors(longer, "t"), Error);
  // Header length pointing past the end.
  auto bad_len = good;
  const uint64_t huge = 1ull << 40;
  std::memcpy(bad_len.data(), &huge, 8);
  EXPECT_THROW(parse_safetensors(bad_len, "t"), Error);
  // Broken JSON.
  auto bad_json = good;
  bad_json[8] = '[';
  bad_json[9] = '{';
  EXPECT_THROW(parse_safetensors(bad_json, "t"), Error);
  // A header that lies about a tensor's size, and one with overlapping tensors.
  auto make = [](const std::string& header, size_t data) {
    std::string h = header;
    while ((h.size() + 8) % 8) h.push_back(' ');
    std::vector<uint8_t> b(8 + h.size() + data, 0);
    const uint64_t n = h.size();
    std::memcpy(b.data(), &n, 8);
    std::memcpy(b.data() + 8, h.data(), h.size());
    return b;
  };
  EXPECT_NO_THROW(parse_safetensors(make(R"({"x":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 8), "t"));
  EXPECT_THROW(parse_safetensors(make(R"({"x":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8), "t"), Error);
  EXPECT_THROW(parse_safetensors(make(R"({"x":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"y":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", 8), "t"), Error);
  EXPECT_THROW(parse_safetensors(make(R"({"x":{"dtype":"Q7","shape":[2],"data_offsets":[0,8]}})", 8), "t"), Error);
  EXPECT_THROW(parse_safetensors(make(R"({"x":{"dtype":"F32","shape":[2]}})", 8), "t"), Error);
  EXPECT_THROW(parse_safetensors(make(R"({"__metadata__":{"a":1}})", 0), "t"), Error);
  // From disk, a missing file.
  EXPECT_THROW(read_safetensors(tmp_path("does_not_exist")), Error);
  const std::string p = tmp_path("trunc.safetensors");
  write_bytes(p, std::vector<uint8_t>(good.begin(), good.end() - 3));
  try {
    read_safetensors(p);
    FAIL() << "accepted a truncated file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("trunc"), std::string::npos) << e.what();
  }
}


// Issue #16: the header is read strictly, and sizes are checked without overflowing.
std::vector<uint8_t> with_header(std::string h, size_t data) {
  while ((h.size() + 8) % 8) h.push_back(' ');
  std::vector<uint8_t> b(8 + h.size() + data, 0);
  const uint64_t n = h.size();
  std::memcpy(b.data(), &n, 8);
  std::memcpy(b.data() + 8, h.data(), h.size());
  return b;
}

std::string refusal(const std::vector<uint8_t>& b) {
  try {
    parse_safetensors(b, "'t'");
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(Safetensors, RefusesATensorNamedTwice) {
  // nlohmann keeps the last of two equal keys: the first tensor's entry would silently vanish.
  const std::string why = refusal(with_header(
      R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", 4));
  EXPECT_NE(why.find("\"x\" appears twice"), std::string::npos) << why;
  const std::string meta = refusal(with_header(R"({"__metadata__":{"a":"1","a":"2"}})", 0));
  EXPECT_NE(meta.find("\"a\" appears twice"), std::string::npos) << meta;
}

TEST(Safetensors, RefusesBytesAfterANulInTheHeader) {
  // nlohmann stops at a NUL byte: whatever follows it in the header was ignored.
  std::string h = R"({"x":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})";
  h.push_back('\0');
  h += R"(,"y":{"dtype":"F32","shape":[1],"data_offsets":[4,8]})";
  const std::string why = refusal(with_header(h, 4));
  EXPECT_NE(why.find("NUL"), std::string::npos) << why;
}

TEST(Safetensors, RefusesAShapeWhoseElementCountOverflows) {
  // 2^32 * 2^32 * 2^32 wraps to 0 in 64 bits: it matched an empty byte range.
  const std::string why = refusal(with_header(
      R"({"x":{"dtype":"F32","shape":[4294967296,4294967296,4294967296],"data_offsets":[0,0]}})", 0));
  EXPECT_NE(why.find("'x'"), std::string::npos) << why;
  EXPECT_NE(why.find("too large"), std::string::npos) << why;
  // 2^62 elements of 4 bytes: the byte count wraps to 0 as well.
  const std::string bytes = refusal(with_header(R"({"x":{"dtype":"F32","shape":[4611686018427387904],"data_offsets":[0,0]}})", 0));
  EXPECT_NE(bytes.find("too large"), std::string::npos) << bytes;
}

}  // namespace
}  // namespace miso::io
