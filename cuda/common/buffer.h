// RAII for device memory, streams and events (llm.c / tiny-cuda-nn habits): DeviceBuffer<T> owns one
// cudaMalloc, Stream and Event own their handles; every call is checked (cuda/common/check.h).
// g++-readable. Copies are explicit (upload/download); nothing here allocates behind the caller's back.
#pragma once

#include <cuda_runtime_api.h>

#include <cstddef>
#include <utility>
#include <vector>

#include "cuda/common/check.h"

namespace miso::cuda {

template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  explicit DeviceBuffer(size_t n) { resize(n); }
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  DeviceBuffer(DeviceBuffer&& o) noexcept : ptr_(std::exchange(o.ptr_, nullptr)), n_(std::exchange(o.n_, 0)) {}
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
    if (this != &o) { release(); ptr_ = std::exchange(o.ptr_, nullptr); n_ = std::exchange(o.n_, 0); }
    return *this;
  }
  ~DeviceBuffer() { release(); }

  //! Discards the contents; allocates exactly n elements (n == 0 frees).
  void resize(size_t n) {
    release();
    if (n > 0) MISO_CUDA_CHECK(cudaMalloc(reinterpret_cast<void**>(&ptr_), n * sizeof(T)));
    n_ = n;
  }
  //! Grows to at least n elements; never shrinks, so a workspace sized once is reused.
  void reserve(size_t n) { if (n > n_) resize(n); }

  void upload(const T* h, size_t n, cudaStream_t s = nullptr) {
    MISO_CHECK(n <= n_, "DeviceBuffer::upload: ", n, " elements into a buffer of ", n_);
    if (n) MISO_CUDA_CHECK(cudaMemcpyAsync(ptr_, h, n * sizeof(T), cudaMemcpyHostToDevice, s));
  }
  void download(T* h, size_t n, cudaStream_t s = nullptr) const {
    MISO_CHECK(n <= n_, "DeviceBuffer::download: ", n, " elements from a buffer of ", n_);
    if (n) MISO_CUDA_CHECK(cudaMemcpyAsync(h, ptr_, n * sizeof(T), cudaMemcpyDeviceToHost, s));
  }
  std::vector<T> to_host(cudaStream_t s = nullptr) const {
    std::vector<T> h(n_);
    download(h.data(), n_, s);
    MISO_CUDA_CHECK(cudaStreamSynchronize(s));
    return h;
  }
  //! Fills every byte with `byte` (tests poison outputs with 0xFF = NaN for floats).
  void fill_bytes(int byte, cudaStream_t s = nullptr) {
    if (n_) MISO_CUDA_CHECK(cudaMemsetAsync(ptr_, byte, n_ * sizeof(T), s));
  }

  T* data() { return ptr_; }
  const T* data() const { return ptr_; }
  size_t size() const { return n_; }

 private:
  void release() noexcept {
    if (ptr_) cudaFree(ptr_);  // destructor path: an error here cannot be reported
    ptr_ = nullptr;
    n_ = 0;
  }
  T* ptr_ = nullptr;
  size_t n_ = 0;
};

class Stream {
 public:
  Stream() { MISO_CUDA_CHECK(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  ~Stream() { if (s_) cudaStreamDestroy(s_); }
  cudaStream_t get() const { return s_; }
  void sync() const { MISO_CUDA_CHECK(cudaStreamSynchronize(s_)); }

 private:
  cudaStream_t s_ = nullptr;
};

class Event {
 public:
  Event() { MISO_CUDA_CHECK(cudaEventCreate(&e_)); }
  Event(const Event&) = delete;
  Event& operator=(const Event&) = delete;
  ~Event() { if (e_) cudaEventDestroy(e_); }
  void record(cudaStream_t s) { MISO_CUDA_CHECK(cudaEventRecord(e_, s)); }
  cudaEvent_t get() const { return e_; }
  //! Milliseconds from `start` to this event (synchronizes on this event).
  float ms_since(const Event& start) const {
    MISO_CUDA_CHECK(cudaEventSynchronize(e_));
    float ms = 0;
    MISO_CUDA_CHECK(cudaEventElapsedTime(&ms, start.e_, e_));
    return ms;
  }

 private:
  cudaEvent_t e_ = nullptr;
};

}  // namespace miso::cuda
