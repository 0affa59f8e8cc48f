// Inputs the planner's tests share (tests/host/planner/, tests/cuda/planner_cuda_test.cpp): a
// random-weight miso-wta model on disk, and sampled problems with a warm start rolled out from x0.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <string>
#include <sys/stat.h>
#include <vector>

#include "miso/nn/model.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"

namespace miso::test {

//! <tmp>/<tag>_<task>_<K>/<task>/miso-wta.safetensors: an untrained (random) model of n_layer blocks of
//! width n_embd proposing K candidates; returns the models directory.
inline std::string random_miso_wta_dir(const std::string& tag, const std::string& task, int K, std::uint64_t seed,
                                       int n_layer, int n_embd) {
  const std::string dir = ::testing::TempDir() + "/" + tag + "_" + task + "_" + std::to_string(K);
  ::mkdir(dir.c_str(), 0755);
  ::mkdir((dir + "/" + task).c_str(), 0755);
  nn::TransformerConfig c = nn::default_config(task, K);
  c.n_layer = n_layer;
  c.n_embd = n_embd;
  nn::save_model(dir + "/" + task + "/miso-wta.safetensors", nn::make_model(task, c, nn::ModelKind::Transformer, 1, seed));
  return dir;
}

//! B problems of a task and their warm starts: controls (B, H, NU) ~ N(0, 0.1^2), states their rollout.
struct ProblemsWithWarmStart {
  ProblemBatch<float> pb;
  std::vector<float> ws_u, ws_x;
};

inline ProblemsWithWarmStart sampled_with_warm_start(const std::string& task, int B, std::uint64_t seed) {
  ProblemsWithWarmStart b;
  b.pb = sample_problems<float>(task, B, seed % 1000000007ull);
  const TaskShape sh = task_shape(task);
  std::mt19937_64 g(seed);
  std::normal_distribution<float> d(0.f, 0.1f);
  b.ws_u.resize(static_cast<size_t>(B) * sh.horizon * sh.nu);
  for (float& v : b.ws_u) v = d(g);
  b.ws_x.resize(static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx);
  std::vector<float> cost(B);
  evaluate_candidates<float>(b.pb, b.ws_u.data(), 1, b.ws_x.data(), cost.data());
  return b;
}

}  // namespace miso::test
