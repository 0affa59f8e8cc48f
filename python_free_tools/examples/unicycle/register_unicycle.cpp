// The example task's registration: its traits and its problem sampler. This is the one file that
// includes miso/register_task.hpp, so the CPU solvers and the training loss are instantiated here.
#include "register_unicycle.hpp"

#include "kernels/common/splitmix64.hpp"
#include "miso/register_task.hpp"
#include "miso/task_registry.hpp"
#include "unicycle_task.hpp"

namespace unicycle {

#if defined(UNICYCLE_HAS_CUDA)
void register_unicycle_cuda();  // unicycle_cuda.cu
#endif

namespace {

// miso's splitmix64 (kernels/common/splitmix64.hpp): a tiny reproducible stream, enough for a
// sampler (any seeded RNG will do).
struct SplitMix {
  std::uint64_t s;
  double uniform(double lo, double hi) { return lo + (hi - lo) * miso::splitmix64_unit(miso::splitmix64_next(s)); }
};

}  // namespace

void sample_unicycle_problem(std::uint64_t seed, double* x0, double* ref) {
  SplitMix rng{seed};
  const double heading = rng.uniform(-0.3, 0.3);
  const double gx = 4.0, gy = rng.uniform(-1.0, 1.0);
  const double ox = rng.uniform(1.7, 2.3), oy = 0.5 * gy + rng.uniform(-0.3, 0.3);
  const double x[UnicycleTask::NX] = {0.0, 0.0, heading, ox, oy};
  for (int i = 0; i < UnicycleTask::NX; ++i) x0[i] = x[i];
  for (int t = 0; t <= UnicycleTask::H; ++t) {
    double* r = ref + t * UnicycleTask::NX;
    r[0] = gx; r[1] = gy; r[2] = 0; r[3] = ox; r[4] = oy;  // the goal, and the obstacle for readers
  }
}

void register_unicycle_task() {
  miso::TaskTraits t;
  t.description = "example: unicycle to a goal around an obstacle (python_free_tools/examples/unicycle)";
  t.optimizer = miso::Optimizer::BoxDdp;  // the control box is explicit
  t.episode_steps = 25;
  t.learning_rate = 1e-3;
  t.loss_ctrl = 1.0;
  t.loss_state = 0.01;
  t.loss_pd = 0.01;
  t.reference_format = miso::ReferenceFormat::Goal;
  t.violation_beta = 100;  // Λ = argmin J + 100 * (control-box excess + obstacle penetration)
  miso::register_task<UnicycleTask>(t, &sample_unicycle_problem);  // the plant: the model itself
#if defined(UNICYCLE_HAS_CUDA)
  register_unicycle_cuda();  // --backend cuda
#endif
}

}  // namespace unicycle
