// Host side of the GPU training loss (cuda/nn/loss.h): the by-name table of per-task launchers
// (filled by register_builtin_loss_kernels() and register_task_loss<Task>(), cuda/nn/loss_impl.cuh)
// and the dispatch. Tested in tests/cuda/loss_test.cpp.
#include "cuda/nn/loss.h"

#include <mutex>
#include <vector>

#include "miso/error.hpp"

namespace miso::cuda::train {

namespace {
struct Entry {
  std::string name;
  LaunchLossFn fn = nullptr;
};
struct Table {
  std::mutex mu;
  std::vector<Entry> tasks;
};
Table& table() {
  static Table* t = new Table;  // never destroyed: may be used from static destructors' time
  return *t;
}
LaunchLossFn find(const std::string& task) {
  Table& t = table();
  std::lock_guard<std::mutex> lock(t.mu);
  for (const auto& e : t.tasks)
    if (e.name == task) return e.fn;
  return nullptr;
}
}  // namespace

void register_loss_kernels(const std::string& task, LaunchLossFn fn) {
  MISO_CHECK(fn != nullptr, "register_loss_kernels: null launcher for task '", task, "'");
  Table& t = table();
  std::lock_guard<std::mutex> lock(t.mu);
  for (auto& e : t.tasks)
    if (e.name == task) {
      e.fn = fn;
      return;
    }
  t.tasks.push_back({task, fn});
}

bool has_loss_kernels(const std::string& task) { return find(task) != nullptr; }

LaunchLossFn loss_kernels(const std::string& task) {
  const LaunchLossFn fn = find(task);
  if (!fn)
    throw Error("CUDA loss: task '" + task + "' has no GPU loss kernels (built-ins: call miso::cuda::register_backend() or "
                "miso::cuda::train::register_builtin_loss_kernels(); your own task: miso::cuda::register_task<Task>() "
                "from cuda/register_task.cuh)");
  return fn;
}

void miso_loss(const std::string& task, nn::LossKind kind, const nn::LossWeights& w, const float* y, const double* u_mean,
               const double* u_scale, const float* u_star, const float* x_star, int B, int K, float* dy, float grad_scale,
               double* terms, LossWorkspace& ws, cudaStream_t s) {
  loss_kernels(task)(kind, w, y, u_mean, u_scale, u_star, x_star, B, K, dy, grad_scale, terms, ws, s);
}

}  // namespace miso::cuda::train
