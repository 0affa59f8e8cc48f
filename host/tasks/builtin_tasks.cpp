// The built-in tasks (listed in kernels/tasks/builtin_tasks.hpp), registered through the same
// make_task_entry<Task>() a user's task uses (miso/register_task.hpp): their traits are the paper's
// per-task tables (spec/reference.md §1, §3, §9, §10), their samplers draw the reference
// implementations' own instances.
#include <cmath>
#include <memory>
#include <vector>

#include "host/core/numpy_random.hpp"
#include "host/tasks/driving_scenario.hpp"
#include "host/tasks/reacher_mujoco.hpp"
#include "kernels/tasks/builtin_tasks.hpp"
#include "miso/register_task.hpp"

namespace miso {

namespace {

double round2(double v) { return std::nearbyint(v * 100.0) / 100.0; }  // np.round(v, 2): half to even

// boxddp_utils.generate_combination: np.random.seed(seed), five uniforms rounded to 2 decimals, float32.
void sample_cartpole(std::uint64_t seed, double* x0, double* ref) {
  host::NumpyLegacyRandom rng(static_cast<std::uint32_t>(seed));
  const double pi = km::kPi;
  x0[0] = float(round2(rng.uniform(-2, 2)));
  x0[1] = float(round2(rng.uniform(-1, 1)));
  x0[2] = float(round2(rng.uniform(-pi / 2, pi / 2)));
  x0[3] = float(round2(rng.uniform(-pi / 4, pi / 4)));
  const double goal = float(round2(rng.uniform(-2, 2)));
  for (int t = 0; t <= CartpoleTask::H; ++t) {
    ref[t * 4 + 0] = goal;
    ref[t * 4 + 1] = ref[t * 4 + 2] = ref[t * 4 + 3] = 0;
  }
}

// dm_control reacher initialize_episode with RandomState(seed): joint angles, then target angle and radius.
void sample_reacher(std::uint64_t seed, double* x0, double* ref) {
  host::NumpyLegacyRandom rng(static_cast<std::uint32_t>(seed));
  const ReacherTask::Params p{};
  const double th1 = rng.uniform(-km::kPi, km::kPi);
  const double th2 = rng.uniform(-p.wrist_limit, p.wrist_limit);
  const double angle = rng.uniform(0, 2 * km::kPi), radius = rng.uniform(0.05, 0.20);
  const double tx = radius * std::sin(angle), ty = radius * std::cos(angle);
  double f[2];
  ReacherTask::finger<double>(p, th1, th2, f);
  const double obs[6] = {th1, th2, tx - f[0], ty - f[1], 0, 0};
  for (int i = 0; i < 6; ++i) x0[i] = float(obs[i]);  // MISO stores observations as float32
  for (int t = 0; t <= ReacherTask::H; ++t)
    for (int i = 0; i < 6; ++i) ref[t * 6 + i] = i == 0 ? float(tx) : (i == 1 ? float(ty) : 0.0);
}

void sample_toy(std::uint64_t, double* x0, double* ref) {  // §10: always from 0, no goal
  x0[0] = 0;
  for (int t = 0; t <= ToyTask::H; ++t) ref[t] = 0;
}

// Driving's plant is not its model: nuPlan's low-pass bicycle at 0.1 s on a procedural scenario,
// the reference re-planned from the plant's state every step (spec/port.md).
class DrivingEnvironment final : public Environment {
 public:
  explicit DrivingEnvironment(std::uint64_t seed) : sc_(host::make_driving_scenario(seed)) {
    for (int i = 0; i < 5; ++i) plant_[i] = sc_.x0[i];
    plant_[5] = 0;  // filtered acceleration starts at rest
  }
  void observe(double* x0, double* reference) const override {
    for (int i = 0; i < 5; ++i) x0[i] = plant_[i];
    host::driving_reference(sc_, t_, plant_, reference);
  }
  void step(const double* controls, const double*) override {
    double next[DrivingPlant::NP];
    DrivingPlant::step<double>(pp_, plant_, controls, next);
    for (int i = 0; i < DrivingPlant::NP; ++i) plant_[i] = next[i];
    t_ += pp_.dt;
  }

 private:
  host::DrivingScenario sc_;
  DrivingPlant::Params pp_{};
  double plant_[DrivingPlant::NP];
  double t_ = 0;
};

// One entry per built-in task (kernels/tasks/builtin_tasks.hpp lists them): its traits, sampler and plants.
TaskEntry builtin_entry(ToyTask) {
  TaskTraits t;
  t.description = "the paper's 1-D two-well example (reference.md §10)";
  t.episode_steps = 5;
  t.loss_ctrl = 0.1;
  t.loss_state = 1.0;
  t.loss_pd = 1.0;
  t.loss_pd_mix = 0.1;
  t.loss_pd_scale = 1.0;
  t.reference_format = ReferenceFormat::GoalOrNothing;
  t.toy_network = true;
  return make_task_entry<ToyTask>(t, &sample_toy);
}

TaskEntry builtin_entry(CartpoleTask) {
  TaskTraits t;
  t.description = "cart-pole swing-up to a goal position, box-DDP";
  t.episode_steps = 50;
  t.loss_ctrl = 1.0;
  t.loss_state = 0.01;
  t.loss_pd = 0.01;
  t.wrap_angle_features = true;
  return make_task_entry<CartpoleTask>(t, &sample_cartpole);
}

TaskEntry builtin_entry(ReacherTask) {
  TaskTraits t;
  t.description = "two-link planar reacher (dm_control), MPPI";
  t.optimizer = Optimizer::Mppi;
  t.episode_steps = 250;
  t.learning_rate = 1e-3;
  t.loss_ctrl = 100.0;
  t.loss_state = 0.0;
  t.loss_pd = 0.1;
  t.reference_format = ReferenceFormat::GoalOrNothing;
  TaskEntry e = make_task_entry<ReacherTask>(t, &sample_reacher);
  // MuJoCo itself as the closed loop's plant, where miso is built with it (--plant mujoco).
  if (host::have_mujoco()) e.plants["mujoco"] = [](std::uint64_t seed) { return host::make_reacher_mujoco_environment(seed); };
  return e;
}

TaskEntry builtin_entry(DrivingTask) {
  TaskTraits t;
  t.description = "autonomous driving on procedural scenarios (nuPlan's bicycle), iLQR";
  t.optimizer = Optimizer::Ilqr;
  t.episode_steps = 150;
  t.learning_rate = 1e-4;
  t.loss_ctrl = 5.0;
  t.loss_state = 0.005;
  t.loss_pd = 0.1;
  t.reference_format = ReferenceFormat::Trajectory;
  t.resimulate_warm_start = true;
  return make_task_entry<DrivingTask>(t, &host::sample_driving_problem, [](std::uint64_t seed) -> std::unique_ptr<Environment> {
    return std::make_unique<DrivingEnvironment>(seed);
  });
}

}  // namespace

std::vector<TaskEntry> builtin_task_entries() {
  std::vector<TaskEntry> v;
  BuiltinTasks::for_each([&](auto task) { v.push_back(builtin_entry(task)); });
  return v;
}

}  // namespace miso
