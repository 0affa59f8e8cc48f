// Host side of the CUDA solve (cuda/solvers/solve.h): options -> POD, task dispatch, the reused
// workspace (one device allocation carved into named arrays, grown only when (B, K, samples) grow),
// upload / launch / download, and the registration behind Backend::Cuda (the task registry's CUDA slots).
// Results must agree with miso/solvers/solve_task.hpp to float tolerance (tests/cuda/solvers_test.cpp).
#include "cuda/solvers/solve.h"

#include <cmath>
#include <limits>
#include <mutex>
#include <type_traits>
#include <vector>

#include "cuda/common/buffer.h"
#include "cuda/common/check.h"
#include "cuda/nn/loss.h"
#include "cuda/nn/train_device.h"
#include "kernels/solvers/noise.hpp"
#include "miso/error.hpp"
#include "miso/tasks.hpp"

namespace miso::cuda {

template <class Task, class S>
void launch_solve_task(const SolveView<S>& v, const dev::Options& o, Mode mode, DeviceSelection sel, SolverImpl impl,
                       cudaStream_t stream);  // cuda/solvers/solve_impl.cuh, instantiated per task

const char* solver_impl_name(SolverImpl impl) {
  return impl == SolverImpl::warp_per_candidate ? "warp_per_candidate" : "thread_per_candidate";
}
bool supports(Optimizer o, SolverImpl impl) {
  for (const OptimizerInfo& r : optimizer_table())
    if (r.id == o) return impl == SolverImpl::warp_per_candidate ? r.cuda_warp : r.cuda_thread;
  return false;
}
Error not_on_cuda(Optimizer o, SolverImpl impl) {
  return Error("optimizer '" + optimizer_name(o) + "' is not implemented on the CUDA backend (" + solver_impl_name(impl) + ")");
}
SolverImpl default_impl(const SolverOptions& o, long long candidates) {
  bool warp = false;
  switch (o.optimizer) {
    case Optimizer::Mppi: warp = o.mppi.samples >= 32 || candidates <= 4096; break;
    case Optimizer::Cem: warp = o.cem.samples >= 32 || candidates <= 4096; break;  // MPPI's rule, not measured for CEM
    case Optimizer::BoxDdp: warp = candidates <= 4096; break;
    case Optimizer::Ilqr: warp = candidates <= 1024; break;
  }
  const SolverImpl want = warp ? SolverImpl::warp_per_candidate : SolverImpl::thread_per_candidate;
  if (supports(o.optimizer, want)) return want;
  const SolverImpl other = warp ? SolverImpl::thread_per_candidate : SolverImpl::warp_per_candidate;
  return supports(o.optimizer, other) ? other : want;  // neither: launch_solve names the optimizer
}

dev::Options make_device_options(const SolverOptions& so, int nx, int nu, int horizon) {
  validate(so, nx, nu, horizon);  // the one definition of valid options (host/core/options.cpp)
  MISO_CHECK(nx <= dev::kMaxDim && nu <= dev::kMaxDim, "CUDA solve: task sizes above ", dev::kMaxDim, " are not supported");
  dev::Options o{};
  o.optimizer = static_cast<int>(so.optimizer);
  const auto& b = so.boxddp;
  o.boxddp = {b.iterations, b.max_linesearch_iter, b.not_improved_lim, b.pnqp_iter, b.linesearch_decay, b.eps, b.best_cost_eps};
  const auto& m = so.mppi;
  o.mppi.updates = m.updates;
  o.mppi.samples = m.samples;
  for (int j = 0; j < nu; ++j) {
    o.mppi.sigma[j] = m.noise_sigma.empty() ? contract::kMppiDefaultSigma : m.noise_sigma[j];
    o.mppi.inv_var[j] = o.mppi.sigma[j] > 0 ? 1.0 / (o.mppi.sigma[j] * o.mppi.sigma[j]) : 0.0;
  }
  o.mppi.lambda = m.lambda;
  o.mppi.seed = m.seed;
  const auto& il = so.ilqr;
  o.ilqr.iterations = il.iterations;
  for (int i = 0; i < nx; ++i) o.ilqr.q_tr[i] = il.state_trust_region.empty() ? 1.0 : il.state_trust_region[i];
  for (int j = 0; j < nu; ++j) o.ilqr.r_tr[j] = il.input_trust_region.empty() ? 1.0 : il.input_trust_region[j];
  const auto& c = so.cem;
  o.cem.iterations = c.iterations;
  o.cem.samples = c.samples;
  o.cem.n_elite = contract::cem_elite_count(c.elite_fraction, c.samples);
  o.cem.momentum = c.momentum;
  for (int j = 0; j < nu; ++j) o.cem.std0[j] = c.init_std.empty() ? contract::kCemDefaultStd : c.init_std[j];
  o.cem.seed = c.seed;
  o.wall_ns = so.wall_ms > 0 ? static_cast<std::uint64_t>(so.wall_ms * 1e6) : 0;
  return o;
}

namespace {
struct TaskKernels {
  std::string name;
  LaunchSolveFn<float> f = nullptr;
  LaunchSolveFn<double> d = nullptr;
};
struct KernelTable {
  std::mutex mu;
  std::vector<TaskKernels> tasks;
};
template <class Task>
TaskKernels builtin_kernels() {
  return {Task::kName, &launch_solve_task<Task, float>, &launch_solve_task<Task, double>};
}
std::vector<TaskKernels> builtin_task_kernels() {  // BuiltinTasks: kernels/tasks/builtin_tasks.hpp
  std::vector<TaskKernels> v;
  BuiltinTasks::for_each([&](auto task) { v.push_back(builtin_kernels<decltype(task)>()); });
  return v;
}
// The built-ins are in the table from the start, so cuda::solve needs no registration call for them
// (register_backend() also fills the host registry's slots behind miso::solve(..., Backend::Cuda)).
KernelTable& kernel_table() {
  static KernelTable* t = [] {  // never destroyed (see context())
    auto* k = new KernelTable;
    k->tasks = builtin_task_kernels();
    return k;
  }();
  return *t;
}
template <class S>
LaunchSolveFn<S> find_kernels(const std::string& task) {
  KernelTable& t = kernel_table();
  std::lock_guard<std::mutex> lock(t.mu);
  for (const auto& k : t.tasks)
    if (k.name == task) {
      if constexpr (std::is_same_v<S, float>) return k.f;
      else return k.d;
    }
  throw Error("CUDA solve: task '" + task + "' has no GPU kernels (built-ins: call miso::cuda::register_backend(); "
              "your own task: miso::cuda::register_task<Task>() from cuda/register_task.cuh)");
}
}  // namespace

template <class S>
void launch_solve(const std::string& task, const SolveView<S>& v, const dev::Options& o, Mode mode, DeviceSelection sel,
                  SolverImpl impl, cudaStream_t stream) {
  find_kernels<S>(task)(v, o, mode, sel, impl, stream);
}

namespace {

//! Named arrays carved from one allocation (llm.c): sizes for (B, K, samples) of one task.
template <class S>
struct Layout {
  size_t off[12] = {}, bytes = 0;
  Layout(int B, int K, int samples, TaskShape sh) {
    const size_t n = static_cast<size_t>(B) * K;
    const size_t sz[12] = {B * sh.nx * sizeof(S), static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx * sizeof(S),
                           B * sizeof(std::uint32_t), n * sh.horizon * sh.nu * sizeof(S), n * sh.horizon * sh.nu * sizeof(S),
                           n * (sh.horizon + 1) * sh.nx * sizeof(S), n * sizeof(S), n * sizeof(S), n * sizeof(int),
                           n * sizeof(std::uint8_t), B * sizeof(int), n * samples * sizeof(double)};
    for (int i = 0; i < 12; ++i) { off[i] = bytes; bytes += (sz[i] + 255) / 256 * 256; }
  }
  SolveView<S> view(unsigned char* base, int B, int K) const {
    SolveView<S> v;
    v.B = B; v.K = K;
    v.x0 = reinterpret_cast<const S*>(base + off[0]);
    v.ref = reinterpret_cast<const S*>(base + off[1]);
    v.ids = reinterpret_cast<const std::uint32_t*>(base + off[2]);
    v.candidates = reinterpret_cast<const S*>(base + off[3]);
    v.u = reinterpret_cast<S*>(base + off[4]);
    v.x = reinterpret_cast<S*>(base + off[5]);
    v.cost = reinterpret_cast<S*>(base + off[6]);
    v.initial_cost = reinterpret_cast<S*>(base + off[7]);
    v.iterations = reinterpret_cast<int*>(base + off[8]);
    v.diverged = reinterpret_cast<std::uint8_t*>(base + off[9]);
    v.selected = reinterpret_cast<int*>(base + off[10]);
    v.mppi_total = reinterpret_cast<double*>(base + off[11]);
    return v;
  }
};

//! The process's solve context: one stream and a workspace that only grows (guarded: one solve at a time).
struct Context {
  std::mutex mu;
  Stream stream;
  DeviceBuffer<unsigned char> mem;
};
Context& context() {
  static Context* c = new Context;  // never destroyed: CUDA may be torn down before static destructors run
  return *c;
}

template <class S>
void up(const S* h, size_t n, const S* d, cudaStream_t s) {
  if (n) MISO_CUDA_CHECK(cudaMemcpyAsync(const_cast<S*>(d), h, n * sizeof(S), cudaMemcpyHostToDevice, s));
}
template <class S>
void down(S* h, size_t n, const S* d, cudaStream_t s) {
  if (n) MISO_CUDA_CHECK(cudaMemcpyAsync(h, d, n * sizeof(S), cudaMemcpyDeviceToHost, s));
}

}  // namespace

int sample_scratch(const SolverOptions& o) {
  return o.optimizer == Optimizer::Mppi ? o.mppi.samples : o.optimizer == Optimizer::Cem ? o.cem.samples : 0;
}

template <class S>
SolveResult<S> solve(const ProblemBatch<S>& pb, const S* candidates, int K, const SolverOptions& options, Mode mode,
                     const Selection<S>& selection, SolverImpl impl) {
  const DeviceSelection sel = device_selection(selection);  // refuses a custom one
  MISO_CHECK(K >= 1 && candidates != nullptr, "CUDA solve: need K >= 1 candidates");
  const TaskShape sh = task_shape(pb.task);
  const dev::Options o = make_device_options(options, sh.nx, sh.nu, sh.horizon);
  const int B = pb.B, H = sh.horizon, NX = sh.nx, NU = sh.nu;
  const size_t n = static_cast<size_t>(B) * K;
  const int samples = sample_scratch(options);
  std::vector<std::uint32_t> ids = pb.ids;
  if (ids.empty())
    for (int b = 0; b < B; ++b) ids.push_back(static_cast<std::uint32_t>(b));
  SolveResult<S> r = SolveResult<S>::sized(B, K, H, NX, NU);

  Context& c = context();
  std::lock_guard<std::mutex> lock(c.mu);
  const Layout<S> L(B, K, samples, sh);
  c.mem.reserve(L.bytes);
  const SolveView<S> v = L.view(c.mem.data(), B, K);
  cudaStream_t s = c.stream.get();
  up(pb.x0.data(), pb.x0.size(), v.x0, s);
  up(pb.reference.data(), pb.reference.size(), v.ref, s);
  up(ids.data(), ids.size(), v.ids, s);
  up(candidates, n * H * NU, v.candidates, s);
  launch_solve<S>(pb.task, v, o, mode, sel, impl, s);
  down(r.controls.data(), r.controls.size(), v.u, s);
  down(r.states.data(), r.states.size(), v.x, s);
  down(r.cost.data(), n, v.cost, s);
  down(r.initial_cost.data(), n, v.initial_cost, s);
  down(r.iterations.data(), n, v.iterations, s);
  down(r.diverged.data(), n, v.diverged, s);
  down(r.selected.data(), static_cast<size_t>(B), v.selected, s);
  c.stream.sync();
  for (int b = 0; b < B; ++b)
    MISO_CHECK(r.selected[b] >= 0, "problem ", b, ": no candidate has a finite cost (every rollout diverged)");
  return r;
}

template <class S>
SolveResult<S> solve(const ProblemBatch<S>& pb, const S* candidates, int K, const SolverOptions& options, Mode mode,
                     const Selection<S>& selection) {
  return ::miso::cuda::solve<S>(pb, candidates, K, options, mode, selection, default_impl(options, static_cast<long long>(pb.B) * K));
}

void register_task_kernels(const std::string& name, LaunchSolveFn<float> f, LaunchSolveFn<double> d) {
  MISO_CHECK(f != nullptr && d != nullptr, "register_task_kernels: null kernels for task '", name, "'");
  // the default-impl overload of solve() has TaskSolveFn's signature; throws unless registered on the host
  set_cuda_solve(name, &::miso::cuda::solve<float>, &::miso::cuda::solve<double>);
  KernelTable& t = kernel_table();
  std::lock_guard<std::mutex> lock(t.mu);
  for (auto& k : t.tasks)
    if (k.name == name) {
      k.f = f;
      k.d = d;
      return;
    }
  t.tasks.push_back({name, f, d});
}

void register_backend() {
  for (const TaskKernels& k : builtin_task_kernels()) register_task_kernels(k.name, k.f, k.d);
  train::register_builtin_loss_kernels();
  train::register_train_engine();
}

#define MISO_CUDA_INSTANTIATE_SOLVE(S)                                                                              \
  template void launch_solve<S>(const std::string&, const SolveView<S>&, const dev::Options&, Mode, DeviceSelection, \
                                SolverImpl, cudaStream_t);                                                          \
  template SolveResult<S> solve<S>(const ProblemBatch<S>&, const S*, int, const SolverOptions&, Mode,              \
                                   const Selection<S>&, SolverImpl);                                                \
  template SolveResult<S> solve<S>(const ProblemBatch<S>&, const S*, int, const SolverOptions&, Mode, const Selection<S>&);
MISO_CUDA_INSTANTIATE_SOLVE(float)
MISO_CUDA_INSTANTIATE_SOLVE(double)

}  // namespace miso::cuda
