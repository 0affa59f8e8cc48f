// Tests of host/tasks/driving_scenario.hpp: reproducibility from the seed, well-formed 41 x 5
// references (kinematically consistent, within DrivingTask's steering bound), events that really
// change the reference while it stays continuous between them, and a closed loop through
// DrivingPlant (kernels/tasks/driving.hpp) with a simple pure-pursuit tracker that stays on the road.
#include "host/tasks/driving_scenario.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "kernels/common/math.hpp"
#include "kernels/tasks/driving.hpp"
#include "miso/error.hpp"

namespace miso::host {
namespace {

constexpr int R = kDrivingRefRows;
using Ref = std::vector<double>;  // (41, 5)

Ref reference(const DrivingScenario& sc, double t, const double* ego /*(5)*/) {
  Ref ref(R * 5);
  driving_reference(sc, t, ego, ref.data());
  return ref;
}
const double* nominal_at(const DrivingScenario& sc, int k) { return sc.nominal.data() + 5 * k; }
int steps(const DrivingScenario& sc) { return static_cast<int>(sc.nominal.size() / 5) - 1; }

// Row-level checks every reference must pass. Tolerances: the planner integrates positions with
// the trapezoid rule at 0.1 s, so a row's travel equals 0.2 s times the mean of its end speeds up to
// (a change of acceleration within the row) * 0.1^2 / 2 <= 4.5 * 0.005 = 0.0225 m; 0.03 m allowed.
// Its chord direction equals the mean heading of its ends exactly on arcs; clothoids and lane-change
// ramps bend it by far less than 0.01 rad over a row's few metres.
::testing::AssertionResult well_formed(const Ref& ref) {
  if (ref.size() != static_cast<size_t>(R * 5)) return ::testing::AssertionFailure() << "size " << ref.size();
  for (int k = 0; k < R; ++k) {
    const double* z = ref.data() + 5 * k;
    for (int i = 0; i < 5; ++i)
      if (!std::isfinite(z[i])) return ::testing::AssertionFailure() << "row " << k << " col " << i << " not finite";
    if (z[2] < -km::kPi || z[2] >= km::kPi) return ::testing::AssertionFailure() << "row " << k << " heading " << z[2];
    if (z[3] < 0) return ::testing::AssertionFailure() << "row " << k << " speed " << z[3];
    if (std::abs(z[4]) > 1.047197 + 1e-12) return ::testing::AssertionFailure() << "row " << k << " steering " << z[4];
    if (k == 0) continue;
    const double* p = z - 5;
    const double dx = z[0] - p[0], dy = z[1] - p[1], dist = std::hypot(dx, dy);
    const double expect = kDrivingRefDt * 0.5 * (p[3] + z[3]);
    if (std::abs(dist - expect) > 0.03)
      return ::testing::AssertionFailure() << "row " << k << ": moved " << dist << " m, speeds say " << expect;
    if (dist > 0.2) {
      const double mean_h = p[2] + 0.5 * km::wrap_angle(z[2] - p[2]);
      const double err = km::wrap_angle(std::atan2(dy, dx) - mean_h);
      if (std::abs(err) > 0.01)
        return ::testing::AssertionFailure() << "row " << k << ": travel direction off heading by " << err;
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(DrivingScenario, SameSeedIsBitIdenticalAndSeedsDiffer) {
  const DrivingScenario a = make_driving_scenario(7), b = make_driving_scenario(7), c = make_driving_scenario(8);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.y, b.y);
  EXPECT_EQ(a.heading, b.heading);
  EXPECT_EQ(a.curvature, b.curvature);
  EXPECT_EQ(a.speed_limit, b.speed_limit);
  EXPECT_EQ(a.nominal, b.nominal);
  EXPECT_EQ(a.x0, b.x0);
  EXPECT_EQ(a.n_lanes, b.n_lanes);
  EXPECT_EQ(a.initial_lane, b.initial_lane);
  ASSERT_EQ(a.events.size(), b.events.size());
  for (size_t i = 0; i < a.events.size(); ++i) {
    EXPECT_EQ(a.events[i].kind, b.events[i].kind);
    EXPECT_EQ(a.events[i].time_s, b.events[i].time_s);
    EXPECT_EQ(a.events[i].end_s, b.events[i].end_s);
    EXPECT_EQ(a.events[i].s_m, b.events[i].s_m);
    EXPECT_EQ(a.events[i].length_m, b.events[i].length_m);
    EXPECT_EQ(a.events[i].lane, b.events[i].lane);
    EXPECT_EQ(a.events[i].speed_mps, b.events[i].speed_mps);
  }
  for (int k = 0; k <= steps(a); k += 10)
    EXPECT_EQ(reference(a, 0.1 * k, nominal_at(a, k)), reference(b, 0.1 * k, nominal_at(b, k))) << "tick " << k;
  EXPECT_NE(a.x, c.x);
  EXPECT_NE(a.nominal, c.nominal);

  double x0a[5], x0b[5], x0c[5], ra[R * 5], rb[R * 5], rc[R * 5];
  sample_driving_problem(11, x0a, ra);
  sample_driving_problem(11, x0b, rb);
  sample_driving_problem(12, x0c, rc);
  EXPECT_TRUE(std::equal(x0a, x0a + 5, x0b) && std::equal(ra, ra + R * 5, rb));
  EXPECT_FALSE(std::equal(x0a, x0a + 5, x0c));
  EXPECT_FALSE(std::equal(ra, ra + R * 5, rc));
}

TEST(DrivingScenario, ReferencesAreWellFormed) {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const DrivingScenario sc = make_driving_scenario(seed);
    ASSERT_EQ(steps(sc), 150);
    for (int k = 0; k <= steps(sc); ++k) {
      const Ref ref = reference(sc, 0.1 * k, nominal_at(sc, k));
      ASSERT_TRUE(well_formed(ref)) << "seed " << seed << " tick " << k;
      for (int j = 0; j < R; ++j) ASSERT_LE(ref[5 * j + 3], 20.0) << "seed " << seed << " tick " << k;
      // Row 0 is the ego's projection; the nominal ego is on the lane path, so it is the ego.
      for (int i = 0; i < 5; ++i) ASSERT_NEAR(ref[i], nominal_at(sc, k)[i], 1e-6) << "seed " << seed << " tick " << k;
    }
  }
  for (std::uint64_t seed = 100; seed < 300; ++seed) {
    double x0[5];
    Ref ref(R * 5);
    sample_driving_problem(seed, x0, ref.data());
    ASSERT_TRUE(well_formed(ref)) << "sample seed " << seed;
    // The perturbation is at most 0.5 m sideways, so row 0 (the projection) is that close.
    EXPECT_LE(std::hypot(ref[0] - x0[0], ref[1] - x0[1]), 0.5 + 1e-6) << "sample seed " << seed;
    EXPECT_EQ(ref[3], x0[3]);
  }
}

TEST(DrivingScenario, NominalRunIsRealistic) {
  // Speeds in [0, 20], accelerations within PDM's [-3, 1.5], and the front bumper never beyond an
  // active stop line or obstacle.
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    const DrivingScenario sc = make_driving_scenario(seed);
    for (int k = 0; k <= steps(sc); ++k) {
      const double* z = nominal_at(sc, k);
      ASSERT_GE(z[3], 0.0);
      ASSERT_LE(z[3], 20.0);
      if (k > 0) {
        const double a = (z[3] - z[3 - 5]) / kDrivingSimDt;
        ASSERT_GE(a, -3.0 - 1e-9) << "seed " << seed << " tick " << k;
        ASSERT_LE(a, 1.5 + 1e-9) << "seed " << seed << " tick " << k;
      }
      const double front = driving_project(sc, z[0], z[1]).s + kDrivingFrontLength;
      for (const DrivingEvent& e : sc.events)
        if ((e.kind == DrivingEventKind::StopLine || e.kind == DrivingEventKind::Obstacle) && e.time_s <= 0.1 * k &&
            0.1 * k < e.end_s)
          ASSERT_LT(front, e.s_m) << "seed " << seed << " tick " << k << " ran " << driving_event_name(e.kind);
    }
  }
}

// Reference at tick k against the one at tick k-1 interpolated to the same times (0.1 s + 0.2 j):
// the largest position (m) and speed (m/s) difference over rows 0..39.
struct Jump {
  double pos = 0, speed = 0;
};
Jump jump(const Ref& prev, const Ref& cur) {
  Jump out;
  for (int j = 0; j + 1 < R; ++j) {
    const double* a = prev.data() + 5 * j;
    const double* b = a + 5;
    const double* c = cur.data() + 5 * j;
    out.pos = std::max(out.pos, std::hypot(c[0] - 0.5 * (a[0] + b[0]), c[1] - 0.5 * (a[1] + b[1])));
    out.speed = std::max(out.speed, std::abs(c[3] - 0.5 * (a[3] + b[3])));
  }
  return out;
}

TEST(DrivingScenario, EventsAreAbruptAndReferencesAreSmoothBetween) {
  // Smooth thresholds: the nominal ego takes the planner's own first 0.1 s, so the next reference
  // continues the last exactly and the difference is only the linear interpolation between rows 0.2 s
  // apart. Positions: a chord's midpoint misses the arc by (0.2 v)^2 / (8 R) = 0.05 m at 20 m/s on a
  // 40 m radius, plus 0.2^2 / 8 = 0.005 s^2 times a change of acceleration (<= 4.5 m/s^2, the IDM's
  // clip range): 0.07 m; 0.15 m allowed. Speeds: a kink of the speed inside a row (the acceleration
  // jumps where a higher limit starts, or bends at the clip) misses its midpoint by up to
  // 4.5 * 0.2 / 4 = 0.225 m/s; 0.25 allowed. Abrupt: an event must move some row by more than 1 m,
  // beyond what any event-free step can. Two ticks apart (0.2 s, one row) no interpolation is involved:
  // the reference must repeat the earlier one shifted by a row, to round-off.
  constexpr double kSmoothPos = 0.15, kSmoothSpeed = 0.25, kAbruptPos = 1.0, kShift = 1e-6;
  double max_shift = 0;
  int count[kDrivingEventKinds] = {0};
  double min_jump[kDrivingEventKinds], max_smooth_pos = 0, max_smooth_speed = 0;
  std::fill(min_jump, min_jump + kDrivingEventKinds, 1e9);
  int n_events = 0;
  for (std::uint64_t seed = 0; seed < 100; ++seed) {
    const DrivingScenario sc = make_driving_scenario(seed);
    n_events += static_cast<int>(sc.events.size());
    EXPECT_GE(sc.events.size(), 1u) << "seed " << seed;
    EXPECT_LE(static_cast<int>(sc.events.size()), sc.opt.max_events) << "seed " << seed;
    Ref prev2, prev = reference(sc, 0.0, nominal_at(sc, 0));
    bool event_at_last_tick = true;  // true at k = 1 too: no reference two ticks back yet
    for (int k = 1; k <= steps(sc); ++k) {
      const double t0 = 0.1 * (k - 1), t1 = 0.1 * k;
      const Ref cur = reference(sc, t1, nominal_at(sc, k));
      const Jump d = jump(prev, cur);
      int started = -1;
      bool ended = false;
      for (const DrivingEvent& e : sc.events) {
        if (e.time_s > t0 && e.time_s <= t1) started = static_cast<int>(e.kind);
        if (e.time_s > t0 && e.time_s <= t1 && e.kind == DrivingEventKind::LaneChange) {
          // Row 0 is still in the old lane; the row lane_change_s (3 s) ahead is in the new one, unless
          // the ramp's 15 m minimum (a slow ego) makes it longer: then the last row, once past it.
          EXPECT_NEAR(driving_project(sc, cur[0], cur[1]).d, e.from_lane * sc.lane_width_m, 1e-6) << "seed " << seed;
          const int j = e.length_m > 15.0 ? 15 : R - 1;
          const DrivingRoadPoint rp = driving_project(sc, cur[5 * j], cur[5 * j + 1]);
          if (j == 15 || rp.s >= e.s_m + e.length_m)
            EXPECT_NEAR(rp.d, e.lane * sc.lane_width_m, 0.05) << "seed " << seed << " tick " << k;
        }
        if (e.end_s > t0 && e.end_s <= t1) ended = true;
      }
      if (started >= 0) {
        ++count[started];
        min_jump[started] = std::min(min_jump[started], d.pos);
        EXPECT_GT(d.pos, kAbruptPos) << "seed " << seed << " tick " << k << " "
                                     << driving_event_name(static_cast<DrivingEventKind>(started));
      } else if (!ended) {
        max_smooth_pos = std::max(max_smooth_pos, d.pos);
        max_smooth_speed = std::max(max_smooth_speed, d.speed);
        EXPECT_LT(d.pos, kSmoothPos) << "seed " << seed << " tick " << k;
        EXPECT_LT(d.speed, kSmoothSpeed) << "seed " << seed << " tick " << k;
        if (!event_at_last_tick) {
          double shift = 0;
          for (int j = 0; j + 1 < R; ++j)
            for (int i = 0; i < 5; ++i) {
              const double e = cur[5 * j + i] - prev2[5 * j + 5 + i];
              shift = std::max(shift, std::abs(i == 2 ? km::wrap_angle(e) : e));
            }
          max_shift = std::max(max_shift, shift);
          EXPECT_LT(shift, kShift) << "seed " << seed << " tick " << k;
        }
      }
      event_at_last_tick = started >= 0 || ended;
      prev2 = prev;
      prev = cur;
    }
  }
  for (int i = 0; i < kDrivingEventKinds; ++i) {
    EXPECT_GT(count[i], 0) << driving_event_name(static_cast<DrivingEventKind>(i));
    std::printf("  %-12s %3d events, smallest jump %.2f m\n", driving_event_name(static_cast<DrivingEventKind>(i)), count[i],
                min_jump[i]);
  }
  std::printf("  %d events in 100 scenarios; between events: max %.4f m, %.4f m/s; shifted by a row: max %.2g\n",
              n_events, max_smooth_pos, max_smooth_speed, max_shift);
}

TEST(DrivingScenario, ClosedLoopPurePursuitStaysOnRoad) {
  // Pure pursuit on the reference path plus P speed control with feed-forward, through the plant.
  const DrivingPlant::Params pp;
  double worst_off_road = 0, worst_lateral = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    const DrivingScenario sc = make_driving_scenario(seed);
    double st[DrivingPlant::NP] = {sc.x0[0], sc.x0[1], sc.x0[2], sc.x0[3], sc.x0[4], 0.0};
    for (int k = 0; k < steps(sc); ++k) {
      const Ref ref = reference(sc, 0.1 * k, st);
      ASSERT_TRUE(well_formed(ref)) << "seed " << seed << " tick " << k;
      const double lookahead = std::max(5.0, 0.8 * st[3]);
      int j = 1;
      while (j + 1 < R && std::hypot(ref[5 * j] - st[0], ref[5 * j + 1] - st[1]) < lookahead) ++j;
      const double dx = ref[5 * j] - st[0], dy = ref[5 * j + 1] - st[1], dist = std::hypot(dx, dy);
      double delta = ref[4];  // standing still: hold the path's steering
      if (dist > 1.0) delta = std::atan(2 * pp.wheelbase * std::sin(km::wrap_angle(std::atan2(dy, dx) - st[2])) / dist);
      delta = std::clamp(delta, -1.0, 1.0);
      const double cmd[2] = {std::clamp((ref[10 + 3] - ref[3]) / 0.4 + 1.0 * (ref[10 + 3] - st[3]), -3.0, 3.0),
                             std::clamp(5.0 * (delta - st[4]), -1.0, 1.0)};
      double next[DrivingPlant::NP];
      DrivingPlant::step(pp, st, cmd, next);
      std::copy(next, next + DrivingPlant::NP, st);
      const DrivingRoadPoint rp = driving_project(sc, st[0], st[1]);
      const double lo = -0.5 * sc.lane_width_m, hi = (sc.n_lanes - 0.5) * sc.lane_width_m;
      const double off_road = std::max({0.0, lo - rp.d, rp.d - hi});
      worst_off_road = std::max(worst_off_road, off_road);
      ASSERT_LE(off_road, 2 * sc.lane_width_m) << "seed " << seed << " tick " << k;
      const Ref here = reference(sc, 0.1 * (k + 1), st);  // row 0: the lane path at the ego
      worst_lateral = std::max(worst_lateral, std::hypot(here[0] - st[0], here[1] - st[1]));
    }
  }
  std::printf("  closed loop, 20 seeds: worst distance outside the road %.3f m, worst distance to the lane path %.3f m\n",
              worst_off_road, worst_lateral);
}

TEST(DrivingScenario, RejectsBadInput) {
  DrivingScenarioOptions o;
  o.min_lanes = 1;
  EXPECT_THROW(make_driving_scenario(0, o), Error);
  const DrivingScenario sc = make_driving_scenario(0);
  double ego[5] = {0, 0, NAN, 0, 0}, ref[R * 5];
  EXPECT_THROW(driving_reference(sc, 0.0, ego, ref), Error);
}

}  // namespace
}  // namespace miso::host
