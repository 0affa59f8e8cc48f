// sample_problem(s) (miso/sampling.hpp): the registered task's sampler (built-ins: host/tasks/builtin_tasks.cpp).
#include "miso/sampling.hpp"

#include <cmath>
#include <vector>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

void sample_problem(const std::string& task, std::uint64_t seed, double* x0, double* ref) {
  find_task(task).sample_problem(seed, x0, ref);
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
