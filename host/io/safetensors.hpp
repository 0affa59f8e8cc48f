// safetensors files (https://github.com/huggingface/safetensors): an 8-byte little-endian header
// length, a JSON header {name: {dtype, shape, data_offsets}, "__metadata__": {str: str}}, then the
// bytes. Used for model files (tensor names = the reference's PyTorch state_dict) and datasets.
// Reading validates everything and names the offending tensor; writing is atomic (temp + rename).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace miso::io {

enum class Dtype { F32, F64, I64, I32, U8 };
const char* dtype_name(Dtype d);
size_t dtype_size(Dtype d);

struct Tensor {
  std::string name;
  Dtype dtype = Dtype::F32;
  std::vector<int64_t> shape;
  std::vector<uint8_t> bytes;  //!< little-endian, row-major, numel * dtype_size bytes
  int64_t numel() const;
};

//! A whole safetensors file in memory: tensors in file order, and the string metadata.
struct SafeTensors {
  std::vector<Tensor> tensors;
  std::map<std::string, std::string> metadata;

  bool has(const std::string& name) const;
  const Tensor& get(const std::string& name) const;  //!< throws naming the tensor if absent

  void add(const std::string& name, Dtype dtype, std::vector<int64_t> shape, const void* data);
  void add_f32(const std::string& name, std::vector<int64_t> shape, const float* data) { add(name, Dtype::F32, std::move(shape), data); }
  void add_f64(const std::string& name, std::vector<int64_t> shape, const double* data) { add(name, Dtype::F64, std::move(shape), data); }
  void add_i64(const std::string& name, std::vector<int64_t> shape, const int64_t* data) { add(name, Dtype::I64, std::move(shape), data); }

  //! The tensor's values, after checking its dtype and (when `shape` is non-empty) its exact shape.
  std::vector<float> f32(const std::string& name, const std::vector<int64_t>& shape = {}) const;
  std::vector<double> f64(const std::string& name, const std::vector<int64_t>& shape = {}) const;
  std::vector<int64_t> i64(const std::string& name, const std::vector<int64_t>& shape = {}) const;
  //! Values converted to double from F32 or F64 (for loading float32 weights into a double model).
  std::vector<double> as_f64(const std::string& name, const std::vector<int64_t>& shape = {}) const;
};

//! Reads and validates `path`: header length and JSON, dtypes, shapes, offsets inside the data, byte
//! counts equal to numel * size, no gaps or overlaps, string-valued metadata. Throws miso::Error.
SafeTensors read_safetensors(const std::string& path);
//! Parses an in-memory file (same checks); `what` names it in messages.
SafeTensors parse_safetensors(const std::vector<uint8_t>& file, const std::string& what);
//! The file image: header padded with spaces to a multiple of 8 bytes, tensors in insertion order.
std::vector<uint8_t> serialize_safetensors(const SafeTensors& st);
//! Writes atomically: `path`.tmp.<pid> is written and flushed, then renamed over `path`.
void write_safetensors(const std::string& path, const SafeTensors& st);
//! Atomic write of raw bytes: miso::write_file_atomic (miso/atomic_file.hpp) for byte vectors.
void write_file_atomic(const std::string& path, const std::vector<uint8_t>& bytes);

std::string shape_string(const std::vector<int64_t>& shape);

}  // namespace miso::io
