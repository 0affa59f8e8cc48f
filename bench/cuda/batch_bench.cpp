// Device-wide batch operations (cuda/batch/batch_ops.h): the hand-written kernel vs Thrust at each
// size, and the CPU reference. CUDA-event timing; inputs and workspaces allocated (and Thrust's
// scratch reserved by a warm-up call) before the timed loop. items_per_second: elements processed.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "fixtures.hpp"
#include "cuda/batch/batch_ops.h"

namespace {

using namespace miso;

cuda::BatchImpl impl_of(benchmark::State& st) { return st.range(2) ? cuda::BatchImpl::thrust : cuda::BatchImpl::kernel; }

// Λ's MinCost argmin over (B, K) device costs. Args: B, K, thrust.
void BM_cuda_batch_select(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  std::vector<float> c(static_cast<size_t>(B) * K);
  std::mt19937_64 g(5);
  std::uniform_real_distribution<float> d(0.f, 100.f);
  for (auto& e : c) e = d(g);
  cuda::DeviceBuffer<float> dc(c.size());
  cuda::DeviceBuffer<int> ds(B);
  dc.upload(c.data(), c.size());
  cuda::BatchWorkspace ws;
  const auto impl = impl_of(st);
  bench::time_on_device(st, [&](cudaStream_t s) { cuda::select_min_cost<float>(dc.data(), B, K, ds.data(), impl, ws, s); });
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * B * K);
  st.SetLabel(cuda::batch_impl_name(impl));
}
BENCHMARK(BM_cuda_batch_select)->ArgsProduct({{64, 1024, 65536, 1 << 20}, {32, 128}, {0, 1}})
    ->ArgNames({"B", "K", "thrust"})->Unit(benchmark::kMicrosecond)->UseManualTime();

// Argmin frequencies of B selections over K candidates. Args: B, K, thrust.
void BM_cuda_batch_histogram(benchmark::State& st) {
  const int B = static_cast<int>(st.range(0)), K = static_cast<int>(st.range(1));
  std::vector<int> sel(B);
  std::mt19937_64 g(6);
  std::uniform_int_distribution<int> d(0, K - 1);
  for (auto& e : sel) e = d(g);
  cuda::DeviceBuffer<int> dsel(B), dcnt(K);
  dsel.upload(sel.data(), B);
  cuda::BatchWorkspace ws;
  const auto impl = impl_of(st);
  bench::time_on_device(st, [&](cudaStream_t s) { cuda::argmin_histogram(dsel.data(), B, K, dcnt.data(), impl, ws, s); });
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * B);
  st.SetLabel(cuda::batch_impl_name(impl));
}
BENCHMARK(BM_cuda_batch_histogram)->ArgsProduct({{1024, 65536, 1 << 20}, {32, 1024}, {0, 1}})
    ->ArgNames({"B", "K", "thrust"})->Unit(benchmark::kMicrosecond)->UseManualTime();

// A dataset shuffle of n indices: Philox keys + Thrust radix sort on the device; the CPU reference.
void BM_cuda_batch_shuffle(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  cuda::DeviceBuffer<int> p(n);
  cuda::BatchWorkspace ws;
  std::uint64_t seed = 1;
  bench::time_on_device(st, [&](cudaStream_t s) { cuda::shuffle_indices(seed++, n, p.data(), ws, s); });
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * n);
  st.SetLabel("thrust");
}
void BM_cpu_batch_shuffle(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  std::uint64_t seed = 1;
  for (auto _ : st) {
    auto p = cuda::shuffle_permutation_reference(seed++, n);
    benchmark::DoNotOptimize(p.data());
  }
  st.SetItemsProcessed(static_cast<int64_t>(st.iterations()) * n);
}
BENCHMARK(BM_cuda_batch_shuffle)->Arg(10000)->Arg(1 << 20)->Arg(1 << 24)->ArgNames({"n"})->Unit(benchmark::kMicrosecond)->UseManualTime();
BENCHMARK(BM_cpu_batch_shuffle)->Arg(10000)->Arg(1 << 20)->ArgNames({"n"})->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
