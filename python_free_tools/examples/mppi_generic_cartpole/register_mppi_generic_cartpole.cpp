// The example task's registration: its traits, its problem sampler and the spec's MPPI settings.
// This is the one file that includes miso/register_task.hpp, so the CPU solvers and the training
// loss are instantiated here (as python_free_tools/examples/unicycle/register_unicycle.cpp).
#include "register_mppi_generic_cartpole.hpp"

#include "kernels/common/math.hpp"
#include "kernels/common/splitmix64.hpp"
#include "miso/register_task.hpp"
#include "miso/task_registry.hpp"
#include "mppi_generic_cartpole_task.hpp"

namespace mppi_generic {

#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
void register_cartpole_cuda();  // mppi_generic_cartpole_cuda.cu
#endif

namespace {

// miso's splitmix64 (kernels/common/splitmix64.hpp): a small reproducible stream for the sampler.
struct SplitMix {
  std::uint64_t s;
  double uniform(double lo, double hi) { return lo + (hi - lo) * miso::splitmix64_unit(miso::splitmix64_next(s)); }
};

}  // namespace

void cartpole_goal(double* goal) {
  goal[0] = 20.0;
  goal[1] = 0.0;
  goal[2] = miso::km::kPi;
  goal[3] = 0.0;
}

void sample_cartpole_problem(std::uint64_t seed, double* x0, double* ref) {
  SplitMix rng{seed};
  x0[0] = rng.uniform(-1.0, 1.0);
  x0[1] = rng.uniform(-0.5, 0.5);
  x0[2] = rng.uniform(-0.3, 0.3);
  x0[3] = rng.uniform(-0.3, 0.3);
  for (int t = 0; t <= CartpoleTask::H; ++t) cartpole_goal(ref + t * CartpoleTask::NX);
}

miso::SolverOptions spec_mppi_options(int samples, std::uint64_t seed) {
  miso::SolverOptions o;
  o.optimizer = miso::Optimizer::Mppi;
  o.mppi.updates = 1;
  o.mppi.samples = samples;
  o.mppi.noise_sigma = {5.0};
  o.mppi.lambda = 0.25;
  o.mppi.seed = seed;
  return o;
}

void register_cartpole_task() {
  miso::TaskTraits t;
  t.description = "example: MPPI-Generic's cart-pole swing-up, H = 100 (python_free_tools/examples/mppi_generic_cartpole)";
  t.optimizer = miso::Optimizer::Mppi;  // the spec's optimizer (its settings: spec_mppi_options)
  t.episode_steps = 5000;               // the spec's closed loop; datagen / eval take --steps
  t.reference_format = miso::ReferenceFormat::Goal;
  t.wrap_angle_features = true;  // theta is unbounded in the state; the network sees it wrapped
  miso::register_task<CartpoleTask>(t, &sample_cartpole_problem);  // the plant: the model itself
#if defined(MPPI_GENERIC_CARTPOLE_HAS_CUDA)
  register_cartpole_cuda();  // --backend cuda
#endif
}

}  // namespace mppi_generic
