// miso::Planner (miso/planner.hpp): the MISO step on the host, read top to bottom in plan():
// the initializer proposes from the problems and their warm starts, the warm start goes in front
// where the initializer adds it, and miso::solve refines and selects on the chosen backend.
#include "miso/planner.hpp"

#include <cmath>
#include <mutex>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

namespace miso {

namespace {
struct PlanStepSlot {
  std::mutex mu;
  std::function<DevicePlanStep(const DevicePlanSetup&)> factory;
};
PlanStepSlot& cuda_plan_step_slot() {
  static PlanStepSlot s;
  return s;
}
}  // namespace

void set_cuda_plan_step(std::function<DevicePlanStep(const DevicePlanSetup&)> factory) {
  std::lock_guard<std::mutex> lock(cuda_plan_step_slot().mu);
  cuda_plan_step_slot().factory = std::move(factory);
}

bool has_cuda_plan_step() {
  std::lock_guard<std::mutex> lock(cuda_plan_step_slot().mu);
  return static_cast<bool>(cuda_plan_step_slot().factory);
}

PlannerOptions default_planner_options(const std::string& task) {
  PlannerOptions o;
  o.task = task;
  const Optimizer opt = default_optimizer(task);
  o.online = online_preset(task, opt);
  o.oracle = oracle_preset(task, opt);
  return o;
}

Planner::Planner(PlannerOptions options) : o_(std::move(options)) {
  shape_ = task_shape(o_.task);  // throws on an unknown task, listing the registered ones
  MISO_CHECK(o_.K >= 1, "planner: K must be >= 1 (got ", o_.K, ")");
  MISO_CHECK(std::isfinite(o_.perturb_sigma) && o_.perturb_sigma >= 0, "planner: perturbation sigma must be a finite number >= 0 (got ",
             o_.perturb_sigma, ")");
  MISO_CHECK(std::isfinite(o_.violation_beta), "planner: violation beta must be finite (got ", o_.violation_beta,
             "; < 0 is the task's)");
  validate(o_.online, shape_.nx, shape_.nu);
  validate(o_.oracle, shape_.nx, shape_.nu);
  entry_ = &find_initializer(o_.initializer);
  InitializerSetup s;
  s.task = o_.task;
  s.shape = shape_;
  s.K = o_.K;
  s.models_dir = o_.models_dir;
  s.perturb_sigma = o_.perturb_sigma;
  s.seed = o_.seed;
  // A model's candidates (no maker of its own): loaded once here, shared with a device step below.
  const bool model_initializer = !entry_->make && entry_->proposes != CandidateCount::None;
  std::shared_ptr<const nn::Model> model;
  if (model_initializer) {
    model = load_proposal_model(s, entry_->model, initializer_proposals(*entry_, o_.K));
    propose_ = model_proposer(model);
  } else {
    propose_ = make_proposer(*entry_, s);
  }
  selection_ = violation_selection<float>(o_.violation_beta >= 0 ? o_.violation_beta : find_task(o_.task).traits.violation_beta);
  candidates_ = propose_ ? initializer_candidates(*entry_, o_.K) : 1;
  if (o_.backend != Backend::Cuda) return;
  MISO_CHECK(find_task(o_.task).cuda_solve<float>() != nullptr, "planner: task '", o_.task,
             "' has no CUDA solve: build miso with CUDA and call miso::cuda::register_backend() (built-in tasks) or "
             "miso::cuda::register_task<Task>() (your own), or use backend cpu");
  std::function<DevicePlanStep(const DevicePlanSetup&)> factory;
  {
    std::lock_guard<std::mutex> lock(cuda_plan_step_slot().mu);
    factory = cuda_plan_step_slot().factory;
  }
  if (!o_.device_forward || !model_initializer || !factory) return;
  DevicePlanSetup d;
  d.task = o_.task;
  d.model = model;
  d.warm_start_slot = entry_->with_warm_start;
  d.solver = solver();
  d.mode = o_.mode;
  d.selection = selection_;
  device_ = factory(d);
}

void Planner::check_inputs(const ProblemBatch<float>& pb, const float* ws_u, const float* ws_x) const {
  MISO_CHECK(pb.task == o_.task, "planner for task '", o_.task, "' was given problems of task '", pb.task, "'");
  validate(pb);
  MISO_CHECK(ws_u != nullptr && ws_x != nullptr, "planner: the warm start (controls and states) is required");
}

std::vector<float> Planner::candidates(const ProblemBatch<float>& pb, const float* ws_u, const float* ws_x) const {
  check_inputs(pb, ws_u, ws_x);
  const int H = shape_.horizon, NU = shape_.nu;
  const size_t per_u = static_cast<size_t>(H) * NU;
  auto warm_start = [&] { return std::vector<float>(ws_u, ws_u + pb.B * per_u); };
  if (!propose_) return warm_start();  // the warm start alone (warm-start, oracle)
  std::vector<std::uint32_t> default_ids;  // solve()'s default: 0..B-1
  if (pb.ids.empty())
    for (int b = 0; b < pb.B; ++b) default_ids.push_back(static_cast<std::uint32_t>(b));
  InitializerInput in;
  in.B = pb.B;
  in.x0 = pb.x0.data();
  in.reference = pb.reference.data();
  in.ws_controls = ws_u;
  in.ws_states = ws_x;
  in.ids = pb.ids.empty() ? default_ids.data() : pb.ids.data();
  const int k = initializer_proposals(*entry_, o_.K);
  std::vector<float> c = propose_(in);
  MISO_CHECK(c.size() == static_cast<size_t>(pb.B) * k * per_u, "initializer '", entry_->name, "' returned ", c.size(),
             " values, expected B * K * H * NU = ", pb.B, " * ", k, " * ", H, " * ", NU);
  if (entry_->with_warm_start) c = with_warm_start_candidate<float>(c, pb.B, k, warm_start(), H, NU);
  return c;
}

SolveResult<float> Planner::plan(const ProblemBatch<float>& pb, const float* ws_u, const float* ws_x) const {
  if (device_) {
    check_inputs(pb, ws_u, ws_x);
    // The device step copies the warm start in as candidate 0 without miso::solve's host-side check of the
    // candidates: that check here, on the warm start as the one candidate it is (the network input is the step's).
    if (entry_->with_warm_start) validate_candidates<float>(pb, ws_u, 1);
    return device_(pb, ws_u, ws_x);
  }
  const std::vector<float> c = candidates(pb, ws_u, ws_x);
  return solve<float>(pb, c.data(), candidates_, solver(), o_.mode, selection_, o_.backend);
}

}  // namespace miso
