// sample_problem per task (miso/sampling.hpp).
#include "miso/sampling.hpp"

#include <cmath>
#include <vector>

#include "host/core/numpy_random.hpp"
#include "host/tasks/driving_scenario.hpp"
#include "miso/error.hpp"
#include "miso/tasks.hpp"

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

}  // namespace

void sample_problem(const std::string& task, std::uint64_t seed, double* x0, double* ref) {
  if (task == "cartpole") return sample_cartpole(seed, x0, ref);
  if (task == "reacher") return sample_reacher(seed, x0, ref);
  if (task == "driving") return host::sample_driving_problem(seed, x0, ref);
  if (task == "toy") {
    x0[0] = 0;
    for (int t = 0; t <= ToyTask::H; ++t) ref[t] = 0;
    return;
  }
  task_shape(task);  // throws the unknown-task error
}

template <class S>
ProblemBatch<S> sample_problems(const std::string& task, int count, std::uint64_t first_seed) {
  MISO_CHECK(count >= 1, "sample_problems: count must be >= 1 (got ", count, ")");
  const TaskShape sh = task_shape(task);
  ProblemBatch<S> pb;
  pb.task = task;
  pb.B = count;
  pb.x0.resize(static_cast<size_t>(count) * sh.nx);
  pb.reference.resize(static_cast<size_t>(count) * (sh.horizon + 1) * sh.nx);
  pb.ids.resize(count);
  // Independent seeds: parallel sampling gives the same batch as a serial loop.
#pragma omp parallel for schedule(dynamic)
  for (int b = 0; b < count; ++b) {
    std::vector<double> x(sh.nx), r((sh.horizon + 1) * sh.nx);
    sample_problem(task, first_seed + b, x.data(), r.data());
    for (int i = 0; i < sh.nx; ++i) pb.x0[b * sh.nx + i] = S(x[i]);
    for (size_t i = 0; i < r.size(); ++i) pb.reference[b * r.size() + i] = S(r[i]);
    pb.ids[b] = static_cast<std::uint32_t>(first_seed + b);
  }
  return pb;
}

template ProblemBatch<float> sample_problems<float>(const std::string&, int, std::uint64_t);
template ProblemBatch<double> sample_problems<double>(const std::string&, int, std::uint64_t);

}  // namespace miso
