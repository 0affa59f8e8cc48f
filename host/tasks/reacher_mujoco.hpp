// The reacher in MuJoCo itself (spec/port.md "Reacher physics"): the arm of dm_control's reacher.xml
// written as MJCF by the project from the published geometry (spec/reference.md §6.2), stepped with
// mj_step. Two users: tests/host/tasks/reacher_mujoco_test.cpp checks the analytic arm of
// kernels/tasks/reacher.hpp against it, and the reacher's closed loop can run on it
// (`miso rollout|eval --plant mujoco`, TaskEntry::plants). Built where CMake finds MuJoCo (Debian's
// libmujoco-dev; MISO_MUJOCO=AUTO|ON|OFF); elsewhere have_mujoco() is false and the rest throws.
#pragma once

#include <cstdint>
#include <memory>

#include "miso/environment.hpp"

struct mjModel_;  // MuJoCo's types (mujoco/mjmodel.h, mjdata.h), for the test's checks of the model
struct mjData_;

namespace miso::host {

//! The MJCF text: capsules 0.12 m and 0.1 m of radius 0.01 at density 1000 (and the finger sphere of
//! radius 0.01 at 0.12 m on the hand), hinges about z with damping 0.01, motors with gear 0.05 and
//! ctrlrange [-1, 1], the wrist limited to +-160 deg with the default solref/solimp, timestep 0.02,
//! the Euler integrator, contacts disabled.
const char* reacher_mjcf();

//! Whether miso was built with MuJoCo, and its version ("" without).
bool have_mujoco();
const char* mujoco_version();

//! One MuJoCo model and data of the reacher. Throws miso::Error without MuJoCo or if it fails to load.
class MujocoReacher {
 public:
  MujocoReacher();
  ~MujocoReacher();
  MujocoReacher(const MujocoReacher&) = delete;
  MujocoReacher& operator=(const MujocoReacher&) = delete;

  //! One mj_step from qpos = (th1, th2), qvel = (w1, w2) with ctrl = (u1, u2) (MuJoCo clamps it to
  //! ctrlrange); qpos and qvel receive the next state.
  void step(double* qpos, double* qvel, const double* ctrl);
  //! Constraint rows active in the last step (the wrist limit: 0 or 1).
  int active_constraints() const;
  //! The finger's position (x, y) at qpos (MuJoCo's forward kinematics).
  void finger(const double* qpos, double* xy);

  const mjModel_* model() const;
  mjData_* data();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

//! The reacher's plant on MuJoCo for the episode with this seed: the problem drawn by the reacher's
//! sampler (joint angles and target), MuJoCo's double state from there; observe() gives
//! (th1, th2, target - finger, w1, w2) and the sampler's reference, step() one mj_step with the
//! solution's first control. Throws miso::Error without MuJoCo.
std::unique_ptr<Environment> make_reacher_mujoco_environment(std::uint64_t seed);

}  // namespace miso::host
