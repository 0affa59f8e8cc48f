// A closed-loop plant (the "environment" of sequential evaluation, DESIGN.md "Sequential"): it holds
// the true state, shows the current problem, and executes the first control of each solution. A task
// without its own plant runs on its model (miso::ModelEnvironment, miso/register_task.hpp).
#pragma once

namespace miso {

class Environment {
 public:
  virtual ~Environment() = default;
  //! The current problem: x0 (NX) and reference ((H+1), NX).
  virtual void observe(double* x0, double* reference) const = 0;
  //! Execute the first control of the solution (controls (H, NU), states (H+1, NX)).
  virtual void step(const double* controls, const double* states) = 0;
};

}  // namespace miso
