// Procedural driving scenarios and their reference planner: miso's substitute for nuPlan logs and
// the PDM-Closed planner (spec/port.md "Driving scenarios", spec/reference.md §5). References are
// 41 x 5 rows (x, y, heading, v, steering) at 0.2 s, the layout DrivingTask (kernels/tasks/driving.hpp)
// tracks; the closed loop runs DrivingPlant at 0.1 s. Everything is a pure function of the seed.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace miso::host {

constexpr int kDrivingRefRows = 41;      //!< reference rows: DrivingTask::H + 1
constexpr double kDrivingRefDt = 0.2;    //!< s between reference rows (DrivingTask's dt)
constexpr double kDrivingSimDt = 0.1;    //!< s per closed-loop step (DrivingPlant's dt)
constexpr double kDrivingFrontLength = 4.049;  //!< m from the rear axle to the front bumper (Pacifica)

//! Scenario generator settings. The IDM values are PDM-Closed's (spec/reference.md §5).
struct DrivingScenarioOptions {
  double duration_s = 15.0;               //!< scenario length (s); the nominal run has duration_s / 0.1 steps
  double lane_width_m = 3.5;              //!< lane width (m)
  int min_lanes = 2, max_lanes = 3;       //!< lanes per road, drawn uniformly (>= 2, so a lane change is always possible)
  int min_events = 2, max_events = 4;     //!< events aimed for per scenario; fewer fit when stops take long
  double first_event_min_s = 1.0;         //!< earliest first event (s)
  double first_event_max_s = 3.0;         //!< latest first event (s)
  double min_speed_limit_mps = 8.0;       //!< posted limits are drawn in [min, max] (m/s); SpeedLimit drops may go lower
  double max_speed_limit_mps = 20.0;
  double min_radius_m = 40.0;             //!< arc radii are drawn in [min, max] (m)
  double max_radius_m = 300.0;
  double max_lateral_accel_mps2 = 2.0;    //!< curve speed sqrt(a_lat / |centerline curvature|) caps the desired speed (m/s^2)
  double anticipation_decel_mps2 = 1.0;   //!< the desired speed drops ahead of lower limits at this rate (m/s^2)
  double accel_max_mps2 = 1.5;            //!< IDM maximum acceleration a (m/s^2)
  double decel_max_mps2 = 3.0;            //!< IDM comfortable deceleration b, and the deceleration clip (m/s^2)
  double min_gap_m = 1.0;                 //!< IDM standstill gap s0 to a stop line or obstacle (m)
  double headway_s = 1.5;                 //!< IDM time headway T (s)
  double lane_change_s = 3.0;             //!< a lane change ramps over the distance the plan covers in this time (>= 15 m)
};

//! Abrupt events: each invalidates the last solution when it appears (and, for the two that end,
//! again when it ends).
enum class DrivingEventKind : int {
  LaneChange = 0,  //!< the target lane jumps to a neighbour; the reference ramps across over ~lane_change_s
  StopLine = 1,    //!< a light turns red at a stop line ahead (stop at 1.5-2.5 m/s^2), green again 1-3 s after
                   //!< the nominal ego has stopped
  Obstacle = 2,    //!< a stopped object appears ahead in the ego's lane (stop at 2.0-2.8 m/s^2, the IDM peaks at
                   //!< the 3 m/s^2 clip); it drives off 1-3 s after the nominal ego has stopped
  SpeedLimit = 3,  //!< the limit changes from 50 m behind the ego to the road's end: up by 3-8 m/s, or, when the
                   //!< plan would not feel a raise, down to 3-8 m/s (at most half) under the plan's top speed
};
constexpr int kDrivingEventKinds = 4;
//! "lane_change", "stop_line", "obstacle", "speed_limit".
const char* driving_event_name(DrivingEventKind kind);

struct DrivingEvent {
  DrivingEventKind kind = DrivingEventKind::LaneChange;
  double time_s = 0;     //!< when it appears (s); always halfway between two 0.1 s ticks
  double end_s = 0;      //!< when it stops applying (s), halfway between ticks; +inf for LaneChange and SpeedLimit,
                         //!< and for a StopLine/Obstacle whose release would fall after the scenario
  double s_m = 0;        //!< road arc length (m): LaneChange ramp start, StopLine line, Obstacle rear, SpeedLimit start
  double length_m = 0;   //!< LaneChange: ramp length along the road (m); 0 otherwise
  int lane = -1;         //!< LaneChange: the new lane; Obstacle: the blocked lane; -1 otherwise
  int from_lane = -1;    //!< LaneChange: the lane it leaves; -1 otherwise
  double speed_mps = 0;  //!< SpeedLimit: the new limit (m/s); 0 otherwise
};

//! A road, its lanes and events, and the run a perfect tracker would drive. Lane i's centerline is
//! the road centerline shifted i * lane_width_m to the left, so lane 0 is the rightmost and the
//! road's paved area spans lateral offsets [-w/2, (n_lanes - 1/2) w].
struct DrivingScenario {
  std::uint64_t seed = 0;                //!< what make_driving_scenario was given
  DrivingScenarioOptions opt;            //!< the options it was made with
  double ds_m = 0.25;                    //!< spacing of the centerline samples (m)
  std::vector<double> s;                 //!< (n) arc length of each sample (m), s[i] = i * ds_m
  std::vector<double> x, y;              //!< (n) centerline position (m)
  std::vector<double> heading;           //!< (n) centerline direction (rad), continuous (not wrapped) for interpolation
  std::vector<double> curvature;         //!< (n) signed curvature (1/m), > 0 turning left; piecewise linear in s
  std::vector<double> speed_limit;       //!< (n) posted limit (m/s) before any SpeedLimit event; piecewise constant
  int n_lanes = 2;                       //!< lanes, all in the direction of travel
  double lane_width_m = 3.5;             //!< lane width (m)
  int initial_lane = 0;                  //!< the ego's lane at t = 0
  std::vector<DrivingEvent> events;      //!< sorted by time_s
  std::array<double, 5> x0{};            //!< initial ego (x, y, heading, v, steering): on its lane, below the limit
  std::vector<double> nominal;           //!< (duration_s / 0.1 + 1, 5) the ego under perfect tracking of the planner,
                                         //!< at t = k * 0.1 s; events are placed relative to it
};

//! Draws the road, lanes and limits, then runs the nominal ego, placing each event relative to it when
//! it fires. The same (seed, opt) gives the same scenario bit for bit; throws miso::Error on bad options.
DrivingScenario make_driving_scenario(std::uint64_t seed, const DrivingScenarioOptions& opt = {});

//! The reference planner at simulation time t (s) for the current ego state: 41 rows of
//! (x, y, heading, v, steering) at t + k * 0.2 s, k = 0..40, along the lane centerline (with the lane
//! offset active at t), with an IDM speed profile toward the current target (the posted limit, slower
//! in curves, lowered ahead of lower values at anticipation_decel_mps2, read 1 s of travel ahead; a red
//! stop line, an obstacle in the lane path's lane, or the road's end as a stopped leader; acceleration
//! clipped to [-decel_max, accel_max]),
//! steering = atan(wheelbase * path curvature) clipped to +-1.047197 rad, heading wrapped to [-pi, pi).
//! Row 0 is the ego's projection onto the lane path, at the ego's speed (floored at 0). Events with
//! time_s <= t < end_s are active.
void driving_reference(const DrivingScenario& sc, double t, const double* ego /*(5)*/, double* ref /*(41,5)*/);

//! The road position of a point: arc length s (m) of its projection onto the centerline, clamped to
//! the road, and signed lateral offset d (m), > 0 to the left.
struct DrivingRoadPoint {
  double s = 0, d = 0;
};
DrivingRoadPoint driving_project(const DrivingScenario& sc, double x, double y);

//! A single problem instance for one-off use: a random scenario and 0.1 s tick, the nominal ego there
//! perturbed (lateral +-0.5 m, heading +-0.1 rad, speed +-10% +-0.5 m/s, steering +-0.05 rad), and its
//! reference at that time. Reproducible from the seed.
void sample_driving_problem(std::uint64_t seed, double* x0 /*(5)*/, double* ref /*(41,5)*/);

}  // namespace miso::host
