// The analytic reacher (kernels/tasks/reacher.hpp) against MuJoCo itself (issue #16, item 6;
// spec/port.md "Reacher physics"): the arm written as MJCF from the published geometry
// (host/tasks/reacher_mujoco.cpp) and stepped by Debian's libmujoco, from the same float32 states
// and controls, over 250-step episodes that drive the wrist into its stop with full torque (and
// slam it from stop to stop) and over random episodes; plus the `--plant mujoco` closed loop.
//
// The bounds, and why:
// - One step from the same float32 state: every component within one float32 ulp of MuJoCo's (or
//   1e-12 absolute, for values near 0). Both sides evaluate the same equations in double (MuJoCo:
//   CRB mass matrix, RNE bias forces, its Newton constraint solver; here the closed forms), so they
//   differ by double rounding, ~1e-16 relative; the float32 cast hides that except when the two
//   doubles straddle a float32 rounding boundary, which moves the result by one ulp. Terms near 0
//   (a wrist at rest in the stop has velocities ~1e-14 rad/s) carry the rounding of their larger
//   terms, ~1e-16 absolute: 1e-12 leaves four orders of margin and is far below a float32 ulp of any
//   angle of the arm. Modelling differences fail it by far: the old hard stop by 20 000 ulps at the
//   first step into the stop (4.8e-3 rad), the time constant 0.02 s instead of MuJoCo's
//   max(0.02, 2 dt) by 0.04 rad, the regularizer from the current configuration instead of
//   qpos0's by 7e-3 rad. Measured: 0 or 1 ulp, 95 % of the steps into the stop and all random
//   steps bit for bit, the worst difference 3e-14 (a velocity ~1e-14 at rest).
// - Whole episodes, both running on their own for 250 steps from one state with one control
//   sequence: every component within 1e-6 (rad, m, rad/s) of MuJoCo's. Per step they differ by at
//   most an ulp, and the arm does not amplify it: joint damping (velocity time constants M / D
//   below 0.07 s) and, in the stop, the limit's damping (b = 52.6 /s) shrink velocity differences by
//   a quarter or more per 0.02 s step, and the angles integrate the velocities. (One ulp apart at a
//   step that starts within an ulp of 160 deg would switch the limit on one side only; that would
//   show here as a failure, and none of these episodes does it.) Measured: 40 of 43 episodes equal
//   bit for bit, the worst difference 3e-14; the old hard stop is 4.8e-3 rad off at step 28.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "host/eval/environment.hpp"
#include "host/tasks/reacher_mujoco.hpp"
#include "kernels/tasks/reacher.hpp"
#include "miso/error.hpp"
#include "miso/sequential.hpp"

#ifdef MISO_HAVE_MUJOCO
#include <mujoco/mujoco.h>
#endif

namespace miso {
namespace {

#ifndef MISO_HAVE_MUJOCO

TEST(ReacherMujoco, SkippedWithoutMujoco) {
  GTEST_SKIP() << "miso was built without MuJoCo (libmujoco-dev not found; python_free_tools/setup.sh installs it): "
                  "the analytic reacher is NOT checked against MuJoCo in this build, and --plant mujoco is absent";
}

TEST(ReacherMujoco, PlantMujocoIsRefusedWithAReason) {
  EXPECT_FALSE(host::have_mujoco());
  try {
    host::make_environment("reacher", 1, "mujoco");
    FAIL() << "expected miso::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("MuJoCo"), std::string::npos) << e.what();
  }
}

#else

using P = ReacherTask::Params;
constexpr double kDeg = km::kPi / 180.0;

// Distance in float32 ulps (0: equal values; +0 and -0 are equal).
int64_t ulps(float a, float b) {
  if (a == b) return 0;
  auto key = [](float f) {
    int32_t i;
    std::memcpy(&i, &f, sizeof i);
    return i < 0 ? int64_t(INT32_MIN) - i : int64_t(i);
  };
  return std::llabs(key(a) - key(b));
}
bool within_one_ulp(float a, float m) { return ulps(a, m) <= 1 || std::fabs(double(a) - double(m)) <= 1e-12; }

// MuJoCo's step of the observation s with control u, cast to float32: qpos, qvel from mj_step, and
// to_target moved by the finger's displacement in MuJoCo's own kinematics (the target is fixed).
void mujoco_step(host::MujocoReacher& arm, const float* s, const float* u, float* out, int* active) {
  double qpos[2] = {s[0], s[1]}, qvel[2] = {s[4], s[5]}, f0[2], f1[2];
  const double ctrl[2] = {u[0], u[1]};
  arm.finger(qpos, f0);
  arm.step(qpos, qvel, ctrl);
  *active = arm.active_constraints();
  arm.finger(qpos, f1);
  out[0] = float(qpos[0]);
  out[1] = float(qpos[1]);
  out[2] = float(double(s[2]) + f0[0] - f1[0]);
  out[3] = float(double(s[3]) + f0[1] - f1[1]);
  out[4] = float(qvel[0]);
  out[5] = float(qvel[1]);
}

// An episode: initial state and the control at each step.
struct Episode {
  const char* kind;
  float s0[6];
  std::vector<float> u;  // (250, 2)
};

std::vector<Episode> stop_episodes() {
  std::vector<Episode> v;
  auto constant = [](float a, float b) {
    std::vector<float> u;
    for (int t = 0; t < 250; ++t) { u.push_back(a); u.push_back(b); }
    return u;
  };
  v.push_back({"wrist +1 from rest", {0.3f, 0.f, 0.1f, -0.05f, 0.f, 0.f}, constant(0, 1)});
  v.push_back({"wrist -1 from rest", {-1.f, 0.5f, 0.02f, 0.1f, 0.f, 0.f}, constant(0, -1)});
  v.push_back({"both +1", {2.f, -1.f, 0.f, 0.f, 0.f, 0.f}, constant(1, 1)});
  v.push_back({"shoulder -1, wrist +1, fast start", {0.f, 2.5f, 0.f, 0.f, -3.f, 6.f}, constant(-1, 1)});
  std::vector<float> slam;  // stop to stop every 25 steps: the fastest arrivals
  for (int t = 0; t < 250; ++t) { slam.push_back(0.2f); slam.push_back((t / 25) % 2 ? -1.f : 1.f); }
  v.push_back({"wrist slammed stop to stop", {0.f, 0.f, 0.05f, 0.05f, 0.f, 0.f}, slam});
  std::mt19937_64 g(5);
  std::uniform_real_distribution<double> d(-1, 1);
  for (int e = 0; e < 8; ++e) {  // random starts, full wrist torque switching sign at random steps
    Episode ep{"random start, full wrist torque", {float(km::kPi * d(g)), float(150 * kDeg * d(g)), float(0.2 * d(g)), float(0.2 * d(g)),
                                                   float(5 * d(g)), float(5 * d(g))}, {}};
    float sign = d(g) < 0 ? -1.f : 1.f;
    for (int t = 0; t < 250; ++t) {
      if (d(g) > 0.96) sign = -sign;
      ep.u.push_back(float(d(g)));
      ep.u.push_back(sign);
    }
    v.push_back(ep);
  }
  return v;
}

std::vector<Episode> random_episodes(int n) {
  std::vector<Episode> v;
  std::mt19937_64 g(17);
  std::uniform_real_distribution<double> d(-1, 1);
  for (int e = 0; e < n; ++e) {
    Episode ep{"random", {float(km::kPi * d(g)), float(159 * kDeg * d(g)), float(0.2 * d(g)), float(0.2 * d(g)), float(8 * d(g)),
                          float(8 * d(g))}, {}};
    for (int t = 0; t < 500; ++t) ep.u.push_back(float(1.2 * d(g)));  // beyond ctrlrange too: MuJoCo clamps
    v.push_back(ep);
  }
  return v;
}

struct StepStats {
  long steps = 0, active = 0, bitwise = 0;
  double worst_abs = 0, max_wrist = 0;
};

// Along MuJoCo's own float32 trajectory: at every step both take the same state and control.
void compare_steps(const Episode& ep, host::MujocoReacher& arm, StepStats* st) {
  const P p{};
  float s[6];
  std::copy(ep.s0, ep.s0 + 6, s);
  for (int t = 0; t < 250; ++t) {
    const float* u = ep.u.data() + 2 * t;
    float mine[6], ref[6];
    int active = 0;
    ReacherTask::step<float>(p, s, u, mine, nullptr);
    mujoco_step(arm, s, u, ref, &active);
    bool same = true;
    for (int i = 0; i < 6; ++i) {
      same = same && mine[i] == ref[i];
      st->worst_abs = std::max(st->worst_abs, std::fabs(double(mine[i]) - double(ref[i])));
      ASSERT_TRUE(within_one_ulp(mine[i], ref[i]))
          << ep.kind << ", step " << t << ", component " << i << ": miso " << mine[i] << " vs MuJoCo " << ref[i] << " ("
          << ulps(mine[i], ref[i]) << " ulps) from state (" << s[0] << ", " << s[1] << ", " << s[2] << ", " << s[3] << ", " << s[4]
          << ", " << s[5] << "), control (" << u[0] << ", " << u[1] << "), limit rows active " << active;
    }
    ++st->steps;
    st->active += active > 0;
    st->bitwise += same;
    st->max_wrist = std::max(st->max_wrist, std::fabs(double(ref[1])));
    std::copy(ref, ref + 6, s);
  }
}

TEST(ReacherMujoco, TheModelIsTheArmsGeometry) {
  host::MujocoReacher arm;
  const mjModel* m = arm.model();
  mjData* d = arm.data();
  const P p{};
  ASSERT_EQ(m->nv, 2);
  EXPECT_EQ(m->opt.timestep, p.dt);
  EXPECT_EQ(m->opt.integrator, mjINT_EULER);
  EXPECT_TRUE(m->opt.disableflags & mjDSBL_CONTACT);
  EXPECT_EQ(m->opt.solver, mjSOL_NEWTON);
  EXPECT_FALSE(m->jnt_limited[0]);
  ASSERT_TRUE(m->jnt_limited[1]);
  EXPECT_EQ(m->jnt_range[2], -p.wrist_limit);  // the same double: the limit activates on the same states
  EXPECT_EQ(m->jnt_range[3], p.wrist_limit);
  EXPECT_EQ(m->jnt_margin[1], 0.0);
  EXPECT_EQ(m->jnt_solref[2], p.solref_timeconst);
  EXPECT_EQ(m->jnt_solref[3], p.solref_dampratio);
  const double solimp[5] = {p.solimp_dmin, p.solimp_dmax, p.solimp_width, p.solimp_midpoint, p.solimp_power};
  for (int i = 0; i < 5; ++i) EXPECT_EQ(m->jnt_solimp[5 + i], solimp[i]) << "solimp[" << i << "]";
  for (int j = 0; j < 2; ++j) {
    EXPECT_EQ(m->dof_damping[j], p.damping);
    EXPECT_EQ(m->actuator_gear[6 * j], p.gear);
    EXPECT_EQ(m->actuator_ctrlrange[2 * j + 1], p.u_max);
  }
  EXPECT_NEAR(m->dof_invweight0[1], ReacherTask::wrist_invweight0(p), 1e-12 * m->dof_invweight0[1]);
  // Mass matrix and bias forces at random configurations: the closed forms of ReacherTask::step.
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> r(-3, 3);
  for (int k = 0; k < 20; ++k) {
    mj_resetData(m, d);
    d->qpos[0] = r(g);
    d->qpos[1] = r(g) * 0.9;
    d->qvel[0] = r(g);
    d->qvel[1] = r(g);
    mj_forward(m, d);
    double M[4];
    mj_fullM(m, M, d->qM);
    const double c = std::cos(d->qpos[1]), sn = std::sin(d->qpos[1]), l1 = p.arm_length;
    const double m11 = p.i1 + p.m1 * p.c1 * p.c1 + p.i2 + p.m2 * (l1 * l1 + p.c2 * p.c2 + 2.0 * l1 * p.c2 * c);
    const double m12 = p.i2 + p.m2 * (p.c2 * p.c2 + l1 * p.c2 * c), m22 = p.i2 + p.m2 * p.c2 * p.c2;
    EXPECT_NEAR(M[0], m11, 1e-12 * m11);
    EXPECT_NEAR(M[1], m12, 1e-12 * m11);
    EXPECT_NEAR(M[3], m22, 1e-12 * m11);
    const double hc = p.m2 * l1 * p.c2 * sn, w1 = d->qvel[0], w2 = d->qvel[1];
    EXPECT_NEAR(d->qfrc_bias[0], -hc * (2 * w1 * w2 + w2 * w2), 1e-12 * m11 * 9);
    EXPECT_NEAR(d->qfrc_bias[1], hc * w1 * w1, 1e-12 * m11 * 9);
  }
}

// The wrist past its limit: MuJoCo's constraint row (efc_*) is the one ReacherTask derives.
TEST(ReacherMujoco, TheLimitRowIsMujocos) {
  host::MujocoReacher arm;
  const mjModel* m = arm.model();
  mjData* d = arm.data();
  const P p{};
  const double tc = std::max(p.solref_timeconst, 2 * p.dt), dmax = p.solimp_dmax;
  for (double past : {-0.1, -2e-3, -7e-4, -3e-4, 3e-4, 8e-4, 0.05}) {  // inside and beyond solimp's width 0.001
    for (double w2 : {-2.0, 0.5, 4.0}) {
      mj_resetData(m, d);
      const double th2 = past < 0 ? -p.wrist_limit + past : p.wrist_limit + past;
      d->qpos[0] = 0.4;
      d->qpos[1] = th2;
      d->qvel[0] = -1;
      d->qvel[1] = w2;
      d->ctrl[0] = 0.3;
      d->ctrl[1] = past < 0 ? -1 : 1;
      mj_forward(m, d);
      ASSERT_EQ(d->nefc, 1) << th2;
      const double side = past < 0 ? -1 : 1, dist = side * (side * p.wrist_limit - th2);
      EXPECT_NEAR(d->efc_pos[0], dist, 1e-15);
      EXPECT_EQ(d->efc_J[1], -side);
      const double imp = ReacherTask::impedance(p, dist);
      EXPECT_NEAR(d->efc_KBIP[2], imp, 1e-14) << "impedance at " << dist;
      EXPECT_NEAR(d->efc_KBIP[0], 1 / (dmax * dmax * tc * tc), 1e-9);
      EXPECT_NEAR(d->efc_KBIP[1], 2 / (dmax * tc), 1e-12);
      EXPECT_NEAR(d->efc_R[0], (1 - imp) / imp * ReacherTask::wrist_invweight0(p), 1e-9 * d->efc_R[0]);
      // The force: MuJoCo's solver against the closed form (through the step's generalized force).
      const double c = std::cos(th2), sn = std::sin(th2), l1 = p.arm_length;
      const double m11 = p.i1 + p.m1 * p.c1 * p.c1 + p.i2 + p.m2 * (l1 * l1 + p.c2 * p.c2 + 2.0 * l1 * p.c2 * c);
      const double m12 = p.i2 + p.m2 * (p.c2 * p.c2 + l1 * p.c2 * c), m22 = p.i2 + p.m2 * p.c2 * p.c2;
      const double hc = p.m2 * l1 * p.c2 * sn, w1 = d->qvel[0];
      const double f1 = p.gear * d->ctrl[0] + hc * (2 * w1 * w2 + w2 * w2) - p.damping * w1;
      const double f2 = p.gear * d->ctrl[1] - hc * w1 * w1 - p.damping * w2, det = m11 * m22 - m12 * m12;
      const double mine = ReacherTask::wrist_limit_force<double>(p, th2, w2, (m11 * f2 - m12 * f1) / det, m11 / det);
      EXPECT_NEAR(d->qfrc_constraint[1], mine, 1e-12 + 1e-9 * std::fabs(mine)) << "past " << past << " w2 " << w2;
      EXPECT_NEAR(d->qfrc_constraint[0], 0.0, 1e-15);
    }
  }
}

TEST(ReacherMujoco, StepsFromTheSameFloat32StatesAgreeToOneUlpIntoTheStop) {
  host::MujocoReacher arm;
  StepStats st;
  for (const Episode& ep : stop_episodes()) {
    StepStats e;
    compare_steps(ep, arm, &e);
    if (HasFatalFailure()) return;
    st.steps += e.steps; st.active += e.active; st.bitwise += e.bitwise;
    st.worst_abs = std::max(st.worst_abs, e.worst_abs); st.max_wrist = std::max(st.max_wrist, e.max_wrist);
  }
  std::printf("[into the stop] %ld steps, %ld with the limit active, %ld bitwise equal, worst |diff| %.3g, wrist up to %.3f deg\n",
              st.steps, st.active, st.bitwise, st.worst_abs, st.max_wrist / kDeg);
  EXPECT_GT(st.active, st.steps / 2);    // the episodes do live in the stop
  EXPECT_GT(st.max_wrist / kDeg, 166.0);  // and pass 160 deg well (MuJoCo's soft limit)
}

TEST(ReacherMujoco, StepsFromTheSameFloat32StatesAgreeToOneUlpOnRandomEpisodes) {
  host::MujocoReacher arm;
  StepStats st;
  for (const Episode& ep : random_episodes(60)) {
    compare_steps(ep, arm, &st);
    if (HasFatalFailure()) return;
  }
  std::printf("[random] %ld steps, %ld with the limit active, %ld bitwise equal, worst |diff| %.3g\n", st.steps, st.active, st.bitwise,
              st.worst_abs);
  EXPECT_GT(st.active, 0);
}

// Both on their own for 250 steps from the same state with the same controls.
TEST(ReacherMujoco, WholeEpisodesStayWithinOneMillionthOfMujoco) {
  host::MujocoReacher arm;
  const P p{};
  std::vector<Episode> eps = stop_episodes();
  for (const Episode& e : random_episodes(30)) eps.push_back(e);
  double worst = 0;
  int equal = 0;
  for (const Episode& ep : eps) {
    float a[6], b[6];
    std::copy(ep.s0, ep.s0 + 6, a);
    std::copy(ep.s0, ep.s0 + 6, b);
    bool same = true;
    for (int t = 0; t < 250; ++t) {
      const float* u = ep.u.data() + 2 * t;
      float an[6], bn[6];
      int active = 0;
      ReacherTask::step<float>(p, a, u, an, nullptr);
      mujoco_step(arm, b, u, bn, &active);
      for (int i = 0; i < 6; ++i) {
        const double diff = std::fabs(double(an[i]) - double(bn[i]));
        worst = std::max(worst, diff);
        same = same && an[i] == bn[i];
        ASSERT_LE(diff, 1e-6) << ep.kind << ", step " << t << ", component " << i << ": miso " << an[i] << " vs MuJoCo " << bn[i];
      }
      std::copy(an, an + 6, a);
      std::copy(bn, bn + 6, b);
    }
    equal += same;
  }
  std::printf("[whole episodes] %d of %zu episodes equal bit for bit, worst |diff| %.3g\n", equal, eps.size(), worst);
}

// Full wrist torque from rest: MuJoCo's arm passes 160 deg and settles at about 164.75 deg.
TEST(ReacherMujoco, FullTorqueRestsPastTheLimitAsInMujoco) {
  host::MujocoReacher arm;
  const P p{};
  float s[6] = {0, 0, 0, 0, 0, 0};
  double peak = 0;
  for (int t = 0; t < 250; ++t) {
    const float u[2] = {0, 1};
    float n[6];
    ReacherTask::step<float>(p, s, u, n, nullptr);
    std::copy(n, n + 6, s);
    peak = std::max(peak, double(s[1]));
  }
  double qpos[2] = {0, 0}, qvel[2] = {0, 0};
  const double ctrl[2] = {0, 1};
  for (int t = 0; t < 250; ++t) arm.step(qpos, qvel, ctrl);
  std::printf("[rest] miso %.4f deg (peak %.4f), MuJoCo %.4f deg\n", s[1] / kDeg, peak / kDeg, qpos[1] / kDeg);
  EXPECT_NEAR(s[1] / kDeg, 164.75, 0.01);
  EXPECT_NEAR(s[1], qpos[1], 1e-6);
  EXPECT_GT(peak / kDeg, 166.0);  // it overshoots the rest angle on the way in
}

// --plant mujoco: the episode's problem from the reacher's sampler, then MuJoCo's own double state:
// the plant observes exactly what MuJoCo stepped alone from there gives (target - finger from
// MuJoCo's kinematics), and starts where the model plant starts (up to its float32 storage).
// Whole episodes of the two plants are not compared: they hold different precisions (the model
// plant rounds its state to float32 each step, as the reference does), and the limit switches on
// or off at a step, so 1e-7 apart at 160 deg can become a step of force apart.
TEST(ReacherMujoco, ThePlantIsMujocoFromTheSampledProblem) {
  ASSERT_TRUE(host::have_mujoco());
  std::mt19937_64 g(23);
  std::uniform_real_distribution<double> d(-1, 1);
  for (std::uint64_t seed : {1000000ull, 1000001ull, 7ull}) {
    auto model = host::make_environment("reacher", seed);
    auto mj = host::make_environment("reacher", seed, "mujoco");
    double x0a[6], x0b[6], ra[66], rb[66], u[20] = {}, x[66] = {};
    model->observe(x0a, ra);
    mj->observe(x0b, rb);
    for (int i = 0; i < 66; ++i) ASSERT_EQ(ra[i], rb[i]);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(x0a[i], x0b[i], 1e-7) << "seed " << seed << " component " << i;
    host::MujocoReacher alone;
    double qpos[2] = {x0a[0], x0a[1]}, qvel[2] = {0, 0}, f[2];
    const double target[2] = {ra[0], ra[1]};
    for (int t = 0; t < 250; ++t) {
      mj->observe(x0b, rb);
      alone.finger(qpos, f);
      const double want[6] = {qpos[0], qpos[1], target[0] - f[0], target[1] - f[1], qvel[0], qvel[1]};
      for (int i = 0; i < 6; ++i) ASSERT_EQ(x0b[i], want[i]) << "seed " << seed << " step " << t << " component " << i;
      u[0] = t < 100 ? 1.0 : d(g);  // first into the stop, then random
      u[1] = t < 100 ? 1.0 : d(g);
      mj->step(u, x);
      alone.step(qpos, qvel, u);
    }
  }
  EXPECT_THROW(host::make_environment("reacher", 1, "bullet"), Error);
  EXPECT_THROW(host::make_environment("cartpole", 1, "mujoco"), Error);
}

TEST(ReacherMujoco, SequentialEpisodesRunOnTheMujocoPlant) {
  SequentialOptions o;
  o.task = "reacher";
  o.episodes = 2;
  o.steps = 20;
  o.first_seed = 1000000;
  o.planner.online = online_preset("reacher", Optimizer::Mppi);
  const SequentialSummary model = run_sequential(o);
  o.plant = "mujoco";
  const SequentialSummary mj = run_sequential(o);
  ASSERT_EQ(mj.n, 2);
  EXPECT_TRUE(std::isfinite(mj.mean));
  // The same episodes on plants that agree to float32 rounding: near the same cost.
  EXPECT_NEAR(mj.mean, model.mean, 1e-3 * std::max(1.0, std::fabs(model.mean)));
}

#endif  // MISO_HAVE_MUJOCO

}  // namespace
}  // namespace miso
