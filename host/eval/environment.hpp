// Closed-loop plants per task. Cart-pole, reacher and the toy execute on their own model (the
// reference's plant is the model, §9); driving runs a procedural scenario on nuPlan's low-pass
// bicycle plant at 0.1 s with the reference re-planned every step (spec/port.md).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

namespace miso::host {

class Environment {
 public:
  virtual ~Environment() = default;
  //! The current problem: x0 (NX) and reference ((H+1), NX).
  virtual void observe(double* x0, double* reference) const = 0;
  //! Execute the first control of the solution (controls (H, NU), states (H+1, NX)).
  virtual void step(const double* controls, const double* states) = 0;
};

std::unique_ptr<Environment> make_environment(const std::string& task, std::uint64_t seed);

}  // namespace miso::host
