// make_device_plan_step (cuda/planner/device_step.h): upload, one graph launch, download.
#include "cuda/planner/device_step.h"

#include <cuda_runtime_api.h>

#include <cmath>
#include <map>
#include <memory>
#include <mutex>

#include "cuda/common/buffer.h"
#include "cuda/common/check.h"
#include "cuda/nn/candidates.h"
#include "cuda/nn/fused_forward.h"
#include "cuda/solvers/solve.h"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/task_registry.hpp"

namespace miso::cuda {
namespace {

// The model's input-trajectory scaler as the candidate kernel takes it (no scaler: identity).
ControlScaler control_scaler(const nn::Model& model, int nu) {
  ControlScaler cs{};
  const auto& sc = model.scalers.input_trajectory;
  for (int d = 0; d < nu; ++d) {
    cs.mean[d] = sc.mean.empty() ? 0.f : float(sc.mean[d]);
    cs.scale[d] = sc.mean.empty() ? 1.f : float(sc.scale[d]);
  }
  return cs;
}

class DeviceStep {
 public:
  explicit DeviceStep(const DevicePlanSetup& s)
      : setup_(s), sh_(task_shape(s.task)), k_(s.model->candidates()), kk_(k_ + (s.warm_start_slot ? 1 : 0)),
        dm_(upload_model(*s.model)), dopt_(make_device_options(s.solver, sh_.nx, sh_.nu, sh_.horizon)) {
    MISO_CHECK(s.model->config.src_len == sh_.horizon, "CUDA planner: the model's src_len ", s.model->config.src_len,
               " is not the task's horizon ", sh_.horizon);
    MISO_CHECK(sh_.nu <= kMaxControlDim, "CUDA planner: ", sh_.nu, " controls, the candidate kernel takes at most ", kMaxControlDim);
    sel_ = device_selection(s.selection);
    cs_ = control_scaler(*s.model, sh_.nu);
    samples_ = sample_scratch(s.solver);
  }
  DeviceStep(const DeviceStep&) = delete;
  DeviceStep& operator=(const DeviceStep&) = delete;
  ~DeviceStep() { drop_graphs(); }

  SolveResult<float> plan(const ProblemBatch<float>& pb, const float* ws_u, const float* ws_x) {
    const int B = pb.B, H = sh_.horizon, NX = sh_.nx, NU = sh_.nu;
    const size_t n = static_cast<size_t>(B) * kk_;
    const std::vector<float> src = nn::network_input(*setup_.model, pb.x0.data(), pb.reference.data(), ws_u, ws_x, B);
    check_network_input(src, B);
    std::vector<std::uint32_t> ids = pb.ids;
    if (ids.empty())
      for (int b = 0; b < B; ++b) ids.push_back(static_cast<std::uint32_t>(b));
    SolveResult<float> r = SolveResult<float>::sized(B, kk_, H, NX, NU);

    std::lock_guard<std::mutex> lock(mu_);
    reserve(B);
    cudaStream_t s = stream_.get();
    src_.upload(src.data(), src.size(), s);
    x0_.upload(pb.x0.data(), pb.x0.size(), s);
    ref_.upload(pb.reference.data(), pb.reference.size(), s);
    ids_.upload(ids.data(), ids.size(), s);
    if (setup_.warm_start_slot) ws_.upload(ws_u, static_cast<size_t>(B) * H * NU, s);
    MISO_CUDA_CHECK(cudaGraphLaunch(graph_for(B), s));
    u_.download(r.controls.data(), r.controls.size(), s);
    x_.download(r.states.data(), r.states.size(), s);
    cost_.download(r.cost.data(), n, s);
    icost_.download(r.initial_cost.data(), n, s);
    iters_.download(r.iterations.data(), n, s);
    div_.download(r.diverged.data(), n, s);
    selected_.download(r.selected.data(), static_cast<size_t>(B), s);
    stream_.sync();
    for (int b = 0; b < B; ++b)
      MISO_CHECK(r.selected[b] >= 0, "problem ", b, ": no candidate has a finite cost (every rollout diverged)");
    return r;
  }

 private:
  // The host path would meet a non-finite input as non-finite candidates, which miso::solve refuses; here
  // the candidates never leave the device, so the input they are made from is checked instead.
  void check_network_input(const std::vector<float>& src, int B) const {
    const size_t per = src.size() / static_cast<size_t>(B), dim = static_cast<size_t>(setup_.model->config.src_dim);
    for (size_t i = 0; i < src.size(); ++i)
      MISO_CHECK(std::isfinite(src[i]), "CUDA planner: problem ", i / per, ": network input [", (i % per) / dim, "][", i % dim,
                 "] is not finite (", src[i], "): a problem or warm-start value is NaN or Inf");
  }

  // Grows every buffer to B problems; graphs hold the old pointers, so they go.
  void reserve(int B) {
    if (B <= capacity_) return;
    drop_graphs();
    const size_t H = sh_.horizon, NX = sh_.nx, NU = sh_.nu, n = static_cast<size_t>(B) * kk_;
    src_.resize(static_cast<size_t>(B) * setup_.model->config.src_len * setup_.model->config.src_dim);
    out_.resize(static_cast<size_t>(B) * H * k_ * NU);
    own_.resize(setup_.warm_start_slot ? static_cast<size_t>(B) * k_ * H * NU : 0);
    ws_.resize(setup_.warm_start_slot ? static_cast<size_t>(B) * H * NU : 0);
    x0_.resize(static_cast<size_t>(B) * NX);
    ref_.resize(static_cast<size_t>(B) * (H + 1) * NX);
    ids_.resize(B);
    cand_.resize(n * H * NU);
    u_.resize(n * H * NU);
    x_.resize(n * (H + 1) * NX);
    cost_.resize(n);
    icost_.resize(n);
    iters_.resize(n);
    div_.resize(n);
    selected_.resize(B);
    mppi_.resize(samples_ > 0 ? n * samples_ : 1);
    capacity_ = B;
  }

  // forward -> candidates (the warm start in slot 0 for MISO*) -> solve and Λ, all on stream s.
  void enqueue(int B, cudaStream_t s) {
    const int H = sh_.horizon, NU = sh_.nu;
    model_forward(dm_, src_.data(), B, out_.data(), s);
    if (!setup_.warm_start_slot) {
      outputs_to_candidates(out_.data(), B, H, k_, NU, cs_, cand_.data(), s);
    } else {
      outputs_to_candidates(out_.data(), B, H, k_, NU, cs_, own_.data(), s);
      const size_t seq = static_cast<size_t>(H) * NU * sizeof(float);  // one control sequence
      MISO_CUDA_CHECK(cudaMemcpy2DAsync(cand_.data(), kk_ * seq, ws_.data(), seq, seq, B, cudaMemcpyDeviceToDevice, s));
      MISO_CUDA_CHECK(cudaMemcpy2DAsync(reinterpret_cast<unsigned char*>(cand_.data()) + seq, kk_ * seq, own_.data(), k_ * seq,
                                        k_ * seq, B, cudaMemcpyDeviceToDevice, s));
    }
    SolveView<float> v;
    v.B = B;
    v.K = kk_;
    v.x0 = x0_.data();
    v.ref = ref_.data();
    v.ids = ids_.data();
    v.candidates = cand_.data();
    v.u = u_.data();
    v.x = x_.data();
    v.cost = cost_.data();
    v.initial_cost = icost_.data();
    v.iterations = iters_.data();
    v.diverged = div_.data();
    v.selected = selected_.data();
    v.mppi_total = mppi_.data();
    launch_solve<float>(setup_.task, v, dopt_, setup_.mode, sel_, default_impl(setup_.solver, static_cast<long long>(B) * kk_), s);
  }

  cudaGraphExec_t graph_for(int B) {
    const auto it = graphs_.find(B);
    if (it != graphs_.end()) return it->second;
    // A caller that plans many batch sizes would otherwise keep a graph for each: start over past a bound.
    if (graphs_.size() >= kMaxGraphs) drop_graphs();
    cudaStream_t s = stream_.get();
    cudaGraph_t g = nullptr;
    MISO_CUDA_CHECK(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal));
    try {
      enqueue(B, s);
    } catch (...) {
      cudaStreamEndCapture(s, &g);  // leave the stream usable; the error is the launcher's
      if (g) cudaGraphDestroy(g);
      (void)cudaGetLastError();  // the invalidated capture's error, which the next launch check would report
      throw;
    }
    MISO_CUDA_CHECK(cudaStreamEndCapture(s, &g));
    cudaGraphExec_t exec = nullptr;
    const cudaError_t e = cudaGraphInstantiate(&exec, g, 0);
    cudaGraphDestroy(g);
    MISO_CUDA_CHECK(e);
    graphs_[B] = exec;
    return exec;
  }

  void drop_graphs() {
    for (auto& [b, exec] : graphs_) cudaGraphExecDestroy(exec);
    graphs_.clear();
  }

  DevicePlanSetup setup_;
  TaskShape sh_;
  int k_, kk_;  // the model's candidates; handed to the solver (k_ + 1 with the warm start)
  DeviceModel dm_;
  dev::Options dopt_;
  DeviceSelection sel_;
  ControlScaler cs_{};
  int samples_ = 0;
  std::mutex mu_;
  Stream stream_;
  int capacity_ = 0;
  DeviceBuffer<float> src_, out_, own_, ws_, x0_, ref_, cand_, u_, x_, cost_, icost_;
  DeviceBuffer<std::uint32_t> ids_;
  DeviceBuffer<int> iters_, selected_;
  DeviceBuffer<std::uint8_t> div_;
  DeviceBuffer<double> mppi_;
  static constexpr size_t kMaxGraphs = 64;  //!< instantiated graphs kept (one per batch size)
  std::map<int, cudaGraphExec_t> graphs_;
};

}  // namespace

DevicePlanStep make_device_plan_step(const DevicePlanSetup& setup) {
  MISO_CHECK(setup.model != nullptr, "CUDA planner: no model");
  auto step = std::make_shared<DeviceStep>(setup);
  return [step](const ProblemBatch<float>& pb, const float* ws_u, const float* ws_x) { return step->plan(pb, ws_u, ws_x); };
}

std::vector<float> predict_on_device(const nn::Model& model, const float* x0s, const float* refs, const float* ws_u,
                                     const float* ws_x, int B) {
  const TaskShape sh = task_shape(model.task);
  const int H = sh.horizon, NU = sh.nu, K = model.candidates();
  MISO_CHECK(model.config.src_len == H, "CUDA predict: the model's src_len ", model.config.src_len, " is not the task's horizon ", H);
  MISO_CHECK(NU <= kMaxControlDim, "CUDA predict: ", NU, " controls, the candidate kernel takes at most ", kMaxControlDim);
  std::vector<float> cand(static_cast<size_t>(B) * K * H * NU);
  if (B == 0) return cand;
  const std::vector<float> src = nn::network_input(model, x0s, refs, ws_u, ws_x, B);
  const DeviceModel dm = upload_model(model);
  const ControlScaler cs = control_scaler(model, NU);
  Stream stream;
  DeviceBuffer<float> d_src(src.size()), d_out(cand.size()), d_cand(cand.size());
  d_src.upload(src.data(), src.size(), stream.get());
  model_forward(dm, d_src.data(), B, d_out.data(), stream.get());
  outputs_to_candidates(d_out.data(), B, H, K, NU, cs, d_cand.data(), stream.get());
  d_cand.download(cand.data(), cand.size(), stream.get());
  stream.sync();
  return cand;
}

void register_planner_step() { set_cuda_plan_step(&make_device_plan_step); }

}  // namespace miso::cuda
