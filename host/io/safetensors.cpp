// safetensors reader/writer; see safetensors.hpp. Little-endian hosts only (checked at compile time).
#include "host/io/safetensors.hpp"

#include "miso/atomic_file.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "host/io/json_checked.hpp"
#include "miso/error.hpp"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "safetensors I/O assumes a little-endian host");

namespace miso::io {

const char* dtype_name(Dtype d) {
  switch (d) {
    case Dtype::F32: return "F32";
    case Dtype::F64: return "F64";
    case Dtype::I64: return "I64";
    case Dtype::I32: return "I32";
    case Dtype::U8: return "U8";
  }
  return "?";
}

size_t dtype_size(Dtype d) {
  switch (d) {
    case Dtype::F32: return 4;
    case Dtype::F64: return 8;
    case Dtype::I64: return 8;
    case Dtype::I32: return 4;
    case Dtype::U8: return 1;
  }
  return 0;
}

static bool parse_dtype(const std::string& s, Dtype* d) {
  static const std::pair<const char*, Dtype> table[] = {
      {"F32", Dtype::F32}, {"F64", Dtype::F64}, {"I64", Dtype::I64}, {"I32", Dtype::I32}, {"U8", Dtype::U8}};
  for (const auto& [name, dt] : table)
    if (s == name) { *d = dt; return true; }
  return false;
}

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

int64_t Tensor::numel() const {
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return 0;  // no product of the others (it may not fit)
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

bool SafeTensors::has(const std::string& name) const {
  return std::any_of(tensors.begin(), tensors.end(), [&](const Tensor& t) { return t.name == name; });
}

const Tensor& SafeTensors::get(const std::string& name) const {
  for (const auto& t : tensors)
    if (t.name == name) return t;
  throw Error("safetensors: tensor '" + name + "' is missing");
}

void SafeTensors::add(const std::string& name, Dtype dtype, std::vector<int64_t> shape, const void* data) {
  MISO_CHECK(!has(name), "safetensors: tensor '", name, "' added twice");
  MISO_CHECK(name != "__metadata__", "safetensors: '__metadata__' is not a tensor name");
  Tensor t;
  t.name = name;
  t.dtype = dtype;
  t.shape = std::move(shape);
  for (int64_t d : t.shape) MISO_CHECK(d >= 0, "safetensors: tensor '", name, "' has a negative dimension");
  t.bytes.resize(static_cast<size_t>(t.numel()) * dtype_size(dtype));
  if (!t.bytes.empty()) std::memcpy(t.bytes.data(), data, t.bytes.size());
  tensors.push_back(std::move(t));
}

template <class T>
static std::vector<T> typed(const SafeTensors& st, const std::string& name, Dtype want, const std::vector<int64_t>& shape) {
  const Tensor& t = st.get(name);
  MISO_CHECK(t.dtype == want, "safetensors: tensor '", name, "' has dtype ", dtype_name(t.dtype), ", expected ", dtype_name(want));
  MISO_CHECK(shape.empty() || t.shape == shape, "safetensors: tensor '", name, "' has shape ", shape_string(t.shape),
             ", expected ", shape_string(shape));
  std::vector<T> out(static_cast<size_t>(t.numel()));
  if (!out.empty()) std::memcpy(out.data(), t.bytes.data(), t.bytes.size());
  return out;
}

std::vector<float> SafeTensors::f32(const std::string& n, const std::vector<int64_t>& s) const { return typed<float>(*this, n, Dtype::F32, s); }
std::vector<double> SafeTensors::f64(const std::string& n, const std::vector<int64_t>& s) const { return typed<double>(*this, n, Dtype::F64, s); }
std::vector<int64_t> SafeTensors::i64(const std::string& n, const std::vector<int64_t>& s) const { return typed<int64_t>(*this, n, Dtype::I64, s); }

std::vector<double> SafeTensors::as_f64(const std::string& name, const std::vector<int64_t>& shape) const {
  const Tensor& t = get(name);
  if (t.dtype == Dtype::F64) return f64(name, shape);
  MISO_CHECK(t.dtype == Dtype::F32, "safetensors: tensor '", name, "' has dtype ", dtype_name(t.dtype), ", expected F32 or F64");
  const auto v = f32(name, shape);
  return std::vector<double>(v.begin(), v.end());
}

// Whether numel(shape) * elem fits int64 (a zero dimension: 0 elements, whatever the others).
static bool byte_count_fits(const std::vector<int64_t>& shape, size_t elem) {
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return true;
  uint64_t n = elem;
  for (int64_t d : shape) {
    if (n > static_cast<uint64_t>(INT64_MAX) / static_cast<uint64_t>(d)) return false;
    n *= static_cast<uint64_t>(d);
  }
  return true;
}

SafeTensors parse_safetensors(const std::vector<uint8_t>& file, const std::string& what) {
  using nlohmann::json;
  MISO_CHECK(file.size() >= 8, what, ": not a safetensors file (", file.size(), " bytes, shorter than the 8-byte header length)");
  uint64_t hlen = 0;
  std::memcpy(&hlen, file.data(), 8);
  MISO_CHECK(hlen <= file.size() - 8, what, ": truncated or corrupt (header length ", hlen, " exceeds the ", file.size() - 8,
             " bytes after it)");
  // Strict: a tensor or metadata key named twice, or anything behind a NUL byte, is refused.
  const json header = parse_json_strict(std::string_view(reinterpret_cast<const char*>(file.data()) + 8, hlen),
                                        what + ": corrupt safetensors header");
  MISO_CHECK(header.is_object(), what, ": corrupt safetensors header (not a JSON object)");
  const size_t data_begin = 8 + hlen, data_size = file.size() - data_begin;
  SafeTensors st;
  struct Span { size_t begin, end; std::string name; };
  std::vector<Span> spans;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& name = it.key();
    const json& v = it.value();
    if (name == "__metadata__") {
      MISO_CHECK(v.is_object(), what, ": __metadata__ is not an object");
      for (auto m = v.begin(); m != v.end(); ++m) {
        MISO_CHECK(m.value().is_string(), what, ": metadata '", m.key(), "' is not a string");
        st.metadata[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    MISO_CHECK(v.is_object() && v.contains("dtype") && v.contains("shape") && v.contains("data_offsets"), what,
               ": tensor '", name, "' lacks dtype, shape or data_offsets");
    Tensor t;
    t.name = name;
    MISO_CHECK(v["dtype"].is_string() && parse_dtype(v["dtype"].get<std::string>(), &t.dtype), what, ": tensor '", name,
               "' has unsupported dtype ", v["dtype"].dump());
    MISO_CHECK(v["shape"].is_array(), what, ": tensor '", name, "' shape is not an array");
    for (const auto& d : v["shape"]) {
      MISO_CHECK(d.is_number_integer() && (d.is_number_unsigned() || d.get<int64_t>() >= 0) && d.get<uint64_t>() <= INT64_MAX,
                 what, ": tensor '", name, "' has an invalid dimension ", d.dump());
      t.shape.push_back(d.get<int64_t>());
    }
    // 2^32 x 2^32 x 2^32 wraps to 0 in 64 bits and matched an empty byte range.
    MISO_CHECK(byte_count_fits(t.shape, dtype_size(t.dtype)), what, ": tensor '", name, "' shape ", shape_string(t.shape),
               " is too large (its byte count does not fit 63 bits)");
    const json& off = v["data_offsets"];
    MISO_CHECK(off.is_array() && off.size() == 2 && off[0].is_number_unsigned() && off[1].is_number_unsigned(), what,
               ": tensor '", name, "' has invalid data_offsets ", off.dump());
    const size_t b = off[0].get<uint64_t>(), e = off[1].get<uint64_t>();
    MISO_CHECK(b <= e && e <= data_size, what, ": truncated or corrupt: tensor '", name, "' bytes [", b, ", ", e,
               ") lie outside the ", data_size, " data bytes");
    MISO_CHECK(e - b == static_cast<size_t>(t.numel()) * dtype_size(t.dtype), what, ": tensor '", name, "' holds ", e - b,
               " bytes but shape ", shape_string(t.shape), " of ", dtype_name(t.dtype), " needs ",
               static_cast<size_t>(t.numel()) * dtype_size(t.dtype));
    t.bytes.assign(file.begin() + static_cast<std::ptrdiff_t>(data_begin + b), file.begin() + static_cast<std::ptrdiff_t>(data_begin + e));
    spans.push_back({b, e, name});
    st.tensors.push_back(std::move(t));
  }
  // The data must be covered exactly, in some order, with no holes or overlaps.
  std::vector<size_t> order(spans.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return spans[a].begin < spans[b].begin; });
  size_t pos = 0;
  for (size_t i : order) {
    MISO_CHECK(spans[i].begin == pos, what, ": corrupt: tensor '", spans[i].name, "' starts at byte ", spans[i].begin,
               " but the previous tensor ends at ", pos, " (overlap or hole)");
    pos = spans[i].end;
  }
  MISO_CHECK(pos == data_size, what, ": corrupt: ", data_size - pos, " trailing bytes after the last tensor");
  // Restore file order (by offset) so a round trip keeps the order of the writer.
  std::vector<Tensor> sorted;
  sorted.reserve(order.size());
  for (size_t i : order) sorted.push_back(std::move(st.tensors[i]));
  st.tensors = std::move(sorted);
  return st;
}

SafeTensors read_safetensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  MISO_CHECK(in.good(), "cannot open '", path, "'");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_safetensors(bytes, "'" + path + "'");
}

std::vector<uint8_t> serialize_safetensors(const SafeTensors& st) {
  nlohmann::ordered_json header = nlohmann::ordered_json::object();
  if (!st.metadata.empty()) {
    nlohmann::ordered_json m = nlohmann::ordered_json::object();
    for (const auto& [k, v] : st.metadata) m[k] = v;
    header["__metadata__"] = m;
  }
  size_t off = 0;
  for (const auto& t : st.tensors) {
    header[t.name] = {{"dtype", dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {off, off + t.bytes.size()}}};
    off += t.bytes.size();
  }
  std::string h = header.dump();
  while ((h.size() + 8) % 8 != 0) h.push_back(' ');
  std::vector<uint8_t> out(8 + h.size() + off);
  const uint64_t hlen = h.size();
  std::memcpy(out.data(), &hlen, 8);
  std::memcpy(out.data() + 8, h.data(), h.size());
  size_t pos = 8 + h.size();
  for (const auto& t : st.tensors) {
    if (!t.bytes.empty()) std::memcpy(out.data() + pos, t.bytes.data(), t.bytes.size());
    pos += t.bytes.size();
  }
  return out;
}

void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes) {
  miso::write_file_atomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

void write_safetensors(const std::string& path, const SafeTensors& st) { write_file_atomic(path, serialize_safetensors(st)); }

}  // namespace miso::io
