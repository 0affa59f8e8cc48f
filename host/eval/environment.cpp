// make_environment (host/eval/environment.hpp).
#include "host/eval/environment.hpp"

#include <vector>

#include "host/tasks/driving_scenario.hpp"
#include "miso/sampling.hpp"
#include "miso/tasks.hpp"

namespace miso::host {

namespace {

// The plant is the model: the next state is step(x0, u_0) in float32, which is the solution's
// states[1] whenever the solution was rolled out from x0 (the reference's cart-pole plant).
template <class Task>
class ModelEnvironment final : public Environment {
 public:
  explicit ModelEnvironment(std::uint64_t seed) : ref_((Task::H + 1) * Task::NX) {
    sample_problem(Task::kName, seed, x_, ref_.data());
  }
  void observe(double* x0, double* reference) const override {
    for (int i = 0; i < Task::NX; ++i) x0[i] = x_[i];
    for (size_t i = 0; i < ref_.size(); ++i) reference[i] = ref_[i];
  }
  void step(const double* controls, const double*) override {
    float x[Task::NX], u[Task::NU], xn[Task::NX];
    for (int i = 0; i < Task::NX; ++i) x[i] = float(x_[i]);
    for (int j = 0; j < Task::NU; ++j) u[j] = float(controls[j]);
    Task::template step<float>(p_, x, u, xn, nullptr);
    for (int i = 0; i < Task::NX; ++i) x_[i] = xn[i];
  }

 private:
  typename Task::Params p_{};
  double x_[Task::NX];
  std::vector<double> ref_;
};

class DrivingEnvironment final : public Environment {
 public:
  explicit DrivingEnvironment(std::uint64_t seed) : sc_(make_driving_scenario(seed)) {
    for (int i = 0; i < 5; ++i) plant_[i] = sc_.x0[i];
    plant_[5] = 0;  // filtered acceleration starts at rest
  }
  void observe(double* x0, double* reference) const override {
    for (int i = 0; i < 5; ++i) x0[i] = plant_[i];
    driving_reference(sc_, t_, plant_, reference);
  }
  void step(const double* controls, const double*) override {
    double next[DrivingPlant::NP];
    DrivingPlant::step<double>(pp_, plant_, controls, next);
    for (int i = 0; i < DrivingPlant::NP; ++i) plant_[i] = next[i];
    t_ += pp_.dt;
  }

 private:
  DrivingScenario sc_;
  DrivingPlant::Params pp_{};
  double plant_[DrivingPlant::NP];
  double t_ = 0;
};

}  // namespace

std::unique_ptr<Environment> make_environment(const std::string& task, std::uint64_t seed) {
  if (task == "driving") return std::make_unique<DrivingEnvironment>(seed);
  return with_task(task, [&](auto t) -> std::unique_ptr<Environment> {
    return std::make_unique<ModelEnvironment<decltype(t)>>(seed);
  });
}

}  // namespace miso::host
