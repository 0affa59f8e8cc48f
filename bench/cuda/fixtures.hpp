// Shared pieces of the GPU benchmarks (bench/cuda/*.cpp): device-resident problems and candidates
// of one solve, a random model of a task on the device, and the CUDA-event timing loop.
// Everything is allocated in the fixture's constructor, before the timed loop.
#pragma once

#include <benchmark/benchmark.h>

#include <cuda_runtime_api.h>

#include <algorithm>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "cuda/common/buffer.h"
#include "cuda/nn/fused_forward.h"
#include "cuda/solvers/solve.h"
#include "miso/nn/model.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/tasks.hpp"

namespace miso::bench {

//! B problems x K candidates of a task on host and device, and the device workspace of a solve.
//! iterations > 0 overrides the preset's iterations (box-DDP, iLQR) or updates (MPPI).
struct SolveFixture {
  std::string task;
  int B, K;
  ProblemBatch<float> pb;
  std::vector<float> cand;
  SolverOptions options;
  cuda::DeviceBuffer<float> x0, ref, c, u, x, cost, icost;
  cuda::DeviceBuffer<std::uint32_t> ids;
  cuda::DeviceBuffer<int> iters, sel;
  cuda::DeviceBuffer<std::uint8_t> div;
  cuda::DeviceBuffer<double> total;
  cuda::SolveView<float> v;
  cuda::dev::Options dopt{};
  SolveFixture(const std::string& t, int B_, int K_, Optimizer opt, int iterations = 0) : task(t), B(B_), K(K_) {
    pb = sample_problems<float>(task, B, 12345);
    const TaskShape sh = task_shape(task);
    std::mt19937_64 g(1);
    std::normal_distribution<float> n(0.f, 0.3f);
    cand.resize(static_cast<size_t>(B) * K * sh.horizon * sh.nu);
    for (auto& e : cand) e = n(g);
    options = online_preset(task, opt);
    if (iterations > 0) { options.ilqr.iterations = iterations; options.boxddp.iterations = iterations; options.mppi.updates = iterations; }
    const size_t nk = static_cast<size_t>(B) * K;
    x0.resize(pb.x0.size()); ref.resize(pb.reference.size()); c.resize(cand.size()); u.resize(cand.size());
    x.resize(nk * (sh.horizon + 1) * sh.nx); cost.resize(nk); icost.resize(nk); ids.resize(B); iters.resize(nk);
    sel.resize(B); div.resize(nk); total.resize(nk * std::max(1, cuda::sample_scratch(options)));
    std::vector<std::uint32_t> h_ids(B);
    for (int b = 0; b < B; ++b) h_ids[b] = b;
    x0.upload(pb.x0.data(), pb.x0.size()); ref.upload(pb.reference.data(), pb.reference.size());
    c.upload(cand.data(), cand.size()); ids.upload(h_ids.data(), B);
    v.B = B; v.K = K; v.x0 = x0.data(); v.ref = ref.data(); v.ids = ids.data(); v.candidates = c.data(); v.u = u.data();
    v.x = x.data(); v.cost = cost.data(); v.initial_cost = icost.data(); v.iterations = iters.data(); v.diverged = div.data();
    v.selected = sel.data(); v.mppi_total = total.data();
    dopt = cuda::make_device_options(options, sh.nx, sh.nu, sh.horizon);
    MISO_CUDA_CHECK(cudaDeviceSynchronize());
  }
};

//! A random model of a task on the device and standardized inputs for B problems. members > 1: an
//! ensemble of `members` single-output networks (K must be 1); otherwise one network of K outputs.
struct ForwardFixture {
  nn::Model model;
  cuda::DeviceModel dm;
  std::vector<float> src;
  cuda::DeviceBuffer<float> d_src, d_out;
  ForwardFixture(const std::string& task, int B, int K, int members = 1) {
    model = nn::make_model(task, nn::default_config(task, K), members > 1 ? nn::ModelKind::Ensemble : nn::ModelKind::Transformer,
                           members, 7);
    dm = cuda::upload_model(model);
    const auto& c = model.config;
    std::mt19937_64 g(3);
    std::normal_distribution<float> n(0.f, 1.f);
    src.resize(static_cast<size_t>(B) * c.src_len * c.src_dim);
    for (auto& e : src) e = n(g);
    d_src.resize(src.size());
    d_src.upload(src.data(), src.size());
    d_out.resize(static_cast<size_t>(B) * c.src_len * dm.candidates() * c.out_dim);
    MISO_CUDA_CHECK(cudaDeviceSynchronize());
  }
};

//! Times `enqueue` (device work on one stream) with CUDA events, after 3 warm-up calls.
inline void time_on_device(benchmark::State& st, const std::function<void(cudaStream_t)>& enqueue) {
  cuda::Stream s;
  cuda::Event t0, t1;
  for (int w = 0; w < 3; ++w) enqueue(s.get());
  s.sync();
  for (auto _ : st) {
    t0.record(s.get());
    enqueue(s.get());
    t1.record(s.get());
    st.SetIterationTime(t1.ms_since(t0) * 1e-3);
  }
}

}  // namespace miso::bench
