// The reacher in MuJoCo (host/tasks/reacher_mujoco.hpp). Without MuJoCo (MISO_HAVE_MUJOCO undefined)
// only the MJCF text and have_mujoco() == false remain; everything else throws.
#include "host/tasks/reacher_mujoco.hpp"

#include <array>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <unistd.h>
#include <vector>

#include "kernels/tasks/reacher.hpp"
#include "miso/error.hpp"
#include "miso/sampling.hpp"

#ifdef MISO_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

namespace miso::host {

const char* reacher_mjcf() {
  // dm_control's reacher.xml without its visual-only parts (floor, walls, target, lights, cameras,
  // materials: contacts are disabled, so they never act), with the integrator spelled out.
  return R"(<mujoco model="miso two-link planar reacher">
  <compiler angle="degree"/>
  <option timestep="0.02" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.01"/>
    <motor gear=".05" ctrlrange="-1 1" ctrllimited="true"/>
  </default>
  <worldbody>
    <body name="arm" pos="0 0 .01">
      <geom name="arm" type="capsule" fromto="0 0 0 0.12 0 0" size=".01" density="1000"/>
      <joint name="shoulder"/>
      <body name="hand" pos=".12 0 0">
        <geom name="hand" type="capsule" fromto="0 0 0 0.1 0 0" size=".01" density="1000"/>
        <joint name="wrist" limited="true" range="-160 160"/>
        <body name="finger" pos=".12 0 0">
          <geom name="finger" type="sphere" size=".01" density="1000"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder"/>
    <motor name="wrist" joint="wrist"/>
  </actuator>
</mujoco>
)";
}

#ifdef MISO_HAVE_MUJOCO

bool have_mujoco() { return true; }
const char* mujoco_version() { return mj_versionString(); }

namespace {

// One compiled model for the process, shared read-only by every MujocoReacher (each has its own
// mjData): MuJoCo's compiler is not for concurrent use, and episodes run in parallel.
const mjModel* shared_model() {
  static std::once_flag once;
  static mjModel* model = nullptr;
  static std::string error;
  std::call_once(once, [] {
    char path[] = "/tmp/miso_reacher_XXXXXX.xml";
    const int fd = mkstemps(path, 4);
    if (fd < 0) { error = "cannot create a temporary file for the reacher's MJCF"; return; }
    const std::string xml = reacher_mjcf();
    const bool written = write(fd, xml.data(), xml.size()) == static_cast<ssize_t>(xml.size());
    close(fd);
    if (!written) { unlink(path); error = "cannot write the reacher's MJCF to a temporary file"; return; }
    std::array<char, 1000> err{};
    model = mj_loadXML(path, nullptr, err.data(), static_cast<int>(err.size()));
    unlink(path);
    if (!model) error = std::string("MuJoCo could not load the reacher's MJCF: ") + err.data();
  });
  MISO_CHECK(model != nullptr, error);
  return model;
}

}  // namespace

struct MujocoReacher::Impl {
  const mjModel* m = nullptr;
  mjData* d = nullptr;
  int finger_body = -1;
};

MujocoReacher::MujocoReacher() : impl_(std::make_unique<Impl>()) {
  impl_->m = shared_model();
  impl_->d = mj_makeData(impl_->m);
  MISO_CHECK(impl_->d != nullptr, "MuJoCo could not allocate the reacher's mjData");
  impl_->finger_body = mj_name2id(impl_->m, mjOBJ_BODY, "finger");
}

MujocoReacher::~MujocoReacher() {
  if (impl_ && impl_->d) mj_deleteData(impl_->d);
}

void MujocoReacher::step(double* qpos, double* qvel, const double* ctrl) {
  // The state is (qpos, qvel) (the reference's rollout sets time, qpos, qvel); the solver's warm
  // start stays from the previous step, as in a running simulation (the constraint problem is
  // strictly convex, so it changes nothing beyond the solver's tolerance).
  mjData* d = impl_->d;
  for (int i = 0; i < 2; ++i) {
    d->qpos[i] = qpos[i];
    d->qvel[i] = qvel[i];
    d->ctrl[i] = ctrl[i];
  }
  mj_step(impl_->m, d);
  for (int i = 0; i < 2; ++i) {
    qpos[i] = d->qpos[i];
    qvel[i] = d->qvel[i];
  }
}

int MujocoReacher::active_constraints() const { return impl_->d->nefc; }

void MujocoReacher::finger(const double* qpos, double* xy) {
  mjData* d = impl_->d;
  d->qpos[0] = qpos[0];
  d->qpos[1] = qpos[1];
  mj_kinematics(impl_->m, d);
  xy[0] = d->xpos[3 * impl_->finger_body];
  xy[1] = d->xpos[3 * impl_->finger_body + 1];
}

const mjModel_* MujocoReacher::model() const { return impl_->m; }
mjData_* MujocoReacher::data() { return impl_->d; }

namespace {

class MujocoReacherEnvironment final : public Environment {
 public:
  explicit MujocoReacherEnvironment(std::uint64_t seed) : ref_((ReacherTask::H + 1) * ReacherTask::NX) {
    double x0[ReacherTask::NX];
    sample_problem("reacher", seed, x0, ref_.data());
    qpos_[0] = x0[0];
    qpos_[1] = x0[1];
    qvel_[0] = x0[4];
    qvel_[1] = x0[5];
    // The target is where the sampler put it: the reference's goal row holds (tx, ty).
    target_[0] = ref_[0];
    target_[1] = ref_[1];
  }
  void observe(double* x0, double* reference) const override {
    double f[2];
    arm_.finger(qpos_, f);
    x0[0] = qpos_[0];
    x0[1] = qpos_[1];
    x0[2] = target_[0] - f[0];
    x0[3] = target_[1] - f[1];
    x0[4] = qvel_[0];
    x0[5] = qvel_[1];
    std::copy(ref_.begin(), ref_.end(), reference);
  }
  void step(const double* controls, const double*) override { arm_.step(qpos_, qvel_, controls); }

 private:
  mutable MujocoReacher arm_;  // finger() runs MuJoCo's kinematics in its mjData
  double qpos_[2], qvel_[2], target_[2];
  std::vector<double> ref_;
};

}  // namespace

std::unique_ptr<Environment> make_reacher_mujoco_environment(std::uint64_t seed) {
  return std::make_unique<MujocoReacherEnvironment>(seed);
}

#else  // no MuJoCo

bool have_mujoco() { return false; }
const char* mujoco_version() { return ""; }

namespace {
[[noreturn]] void no_mujoco() {
  throw Error("miso was built without MuJoCo (install libmujoco-dev, e.g. python_free_tools/setup.sh, and reconfigure)");
}
}  // namespace

struct MujocoReacher::Impl {};
MujocoReacher::MujocoReacher() { no_mujoco(); }
MujocoReacher::~MujocoReacher() = default;
void MujocoReacher::step(double*, double*, const double*) { no_mujoco(); }
int MujocoReacher::active_constraints() const { no_mujoco(); }
void MujocoReacher::finger(const double*, double*) { no_mujoco(); }
const mjModel_* MujocoReacher::model() const { no_mujoco(); }
mjData_* MujocoReacher::data() { no_mujoco(); }
std::unique_ptr<Environment> make_reacher_mujoco_environment(std::uint64_t) { no_mujoco(); }

#endif

}  // namespace miso::host
