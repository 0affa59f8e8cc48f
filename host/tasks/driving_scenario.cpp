// Driving scenario generator and reference planner (host/tasks/driving_scenario.hpp). Random draws
// come from std::mt19937_64 through explicit formulas (no <random> distributions, whose output differs
// between standard libraries). The planner is stateless and integrates its IDM at 0.1 s, the plant's
// step, so the nominal run (which takes the planner's own first 0.1 s) sees references that continue
// each other exactly between events.
#include "host/tasks/driving_scenario.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "kernels/common/math.hpp"
#include "kernels/common/splitmix64.hpp"
#include "kernels/tasks/driving.hpp"
#include "miso/error.hpp"

namespace miso::host {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kSubDt = kDrivingSimDt;    // IDM integration step; two per reference row
constexpr double kStartS = 30.0;            // the ego starts this far along the road (m), room to lag behind
constexpr double kMaxRoadTurn = 75.0 * km::kPi / 180.0;  // road heading stays within this of its start
constexpr double kPreviewS = 1.0;           // s of travel ahead at which the IDM reads its desired speed
constexpr double kStoppedMps = 0.2;         // a stop/obstacle "has stopped the ego" below this speed (m/s)

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : g_(splitmix64(seed)) {}
  double uniform() { return static_cast<double>(g_() >> 11) * 0x1.0p-53; }  // [0, 1), 53 bits
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int index(int n) { return std::min(n - 1, static_cast<int>(uniform() * n)); }

 private:
  std::mt19937_64 g_;
};

// The centerline at arc length s, linearly interpolated between samples (0.25 m apart, so the chord
// error on the tightest 40 m arc is 2e-4 m).
struct Center {
  double x, y, heading, kappa, dkappa;
};
Center center_at(const DrivingScenario& sc, double s) {
  const int n = static_cast<int>(sc.s.size());
  s = std::clamp(s, 0.0, sc.s[n - 1]);
  const int i = std::min(static_cast<int>(s / sc.ds_m), n - 2);
  const double u = (s - sc.s[i]) / sc.ds_m;
  auto lerp = [&](const std::vector<double>& f) { return f[i] + u * (f[i + 1] - f[i]); };
  return {lerp(sc.x), lerp(sc.y), lerp(sc.heading), lerp(sc.curvature),
          (sc.curvature[i + 1] - sc.curvature[i]) / sc.ds_m};
}

// What is in force at one time t: lane ramps, stopped leaders, limit overrides.
struct LaneRamp {
  double s0, length, delta;  // start (m), length (m), lateral jump (m)
};
struct World {
  double d_base = 0;                                   // initial lane's offset (m)
  std::vector<LaneRamp> ramps;                         // active lane changes, summed
  std::vector<double> stops;                           // s (m) of red stop lines and relevant obstacles
  std::vector<std::pair<double, double>> limits;       // (from s, new limit) in time order; later wins
};

struct Offset {
  double d, d1, d2;  // lateral offset (m) and its first two derivatives in s
};
Offset lateral_offset(const World& w, double s) {
  Offset o{w.d_base, 0, 0};
  for (const LaneRamp& r : w.ramps) {
    const double u = (s - r.s0) / r.length;
    if (u <= 0) continue;
    if (u >= 1) { o.d += r.delta; continue; }
    // Quintic smoothstep: zero slope and curvature at both ends, so steering stays continuous.
    o.d += r.delta * u * u * u * (10 - 15 * u + 6 * u * u);
    o.d1 += r.delta * 30 * u * u * (1 - u) * (1 - u) / r.length;
    o.d2 += r.delta * 60 * u * (1 - u) * (1 - 2 * u) / (r.length * r.length);
  }
  return o;
}

// The lane path q(s) = c(s) + d(s) n(s), n the left normal. With m = 1 - kappa d:
// heading = heading_c + atan2(d', m), |dq/ds| = sqrt(m^2 + d'^2), and the curvature is
// (kappa + (d'' m + d' (kappa' d + kappa d')) / (m^2 + d'^2)) / |dq/ds|.
struct PathPoint {
  double x, y, heading, kappa, stretch;  // stretch = |dq/ds|: path metres per road metre
};
PathPoint path_at(const DrivingScenario& sc, const World& w, double s) {
  const Center c = center_at(sc, s);
  const Offset o = lateral_offset(w, s);
  const double m = 1 - c.kappa * o.d, den = m * m + o.d1 * o.d1, stretch = std::sqrt(den);
  return {c.x - o.d * std::sin(c.heading), c.y + o.d * std::cos(c.heading), c.heading + std::atan2(o.d1, m),
          (c.kappa + (o.d2 * m + o.d1 * (c.dkappa * o.d + c.kappa * o.d1)) / den) / stretch, stretch};
}

bool active(const DrivingEvent& e, double t) { return e.time_s <= t && t < e.end_s; }

World world_at(const DrivingScenario& sc, double t) {
  World w;
  w.d_base = sc.initial_lane * sc.lane_width_m;
  for (const DrivingEvent& e : sc.events)
    if (e.kind == DrivingEventKind::LaneChange && active(e, t))
      w.ramps.push_back({e.s_m, e.length_m, (e.lane - e.from_lane) * sc.lane_width_m});
  for (const DrivingEvent& e : sc.events) {
    if (!active(e, t)) continue;
    if (e.kind == DrivingEventKind::StopLine) w.stops.push_back(e.s_m);
    // An obstacle matters while the lane path at its position is inside the blocked lane.
    if (e.kind == DrivingEventKind::Obstacle &&
        std::abs(lateral_offset(w, e.s_m).d - e.lane * sc.lane_width_m) < 0.5 * sc.lane_width_m)
      w.stops.push_back(e.s_m);
    if (e.kind == DrivingEventKind::SpeedLimit) w.limits.push_back({e.s_m, e.speed_mps});
  }
  w.stops.push_back(sc.s.back() - 1.0);  // the road's end is a permanent stop
  return w;
}

// The IDM (PDM-Closed's parameters) toward a desired speed and the nearest stopped leader.
class Planner {
 public:
  Planner(const DrivingScenario& sc, double t, double s0, double v0) : sc_(sc), w_(world_at(sc, t)) {
    const DrivingScenarioOptions& o = sc.opt;
    // Leaders the ego has passed (front more than 2 m beyond) no longer hold it.
    for (double stop : w_.stops)
      if (stop - (s0 + kDrivingFrontLength) > -2.0) leaders_.push_back(stop);
    // Desired speed on a window ahead: min(posted, curve speed), lowered so that it falls at
    // anticipation_decel toward lower values ahead. The window reaches beyond the last row and its
    // preview by the longest such braking distance, so its far end never changes the rows, which keeps
    // calls at different times consistent.
    const double v_cap = std::max(o.max_speed_limit_mps, v0);
    const double window = 8.0 * v_cap + v_cap * v_cap / (2 * o.anticipation_decel_mps2) + 50.0;
    const int n = static_cast<int>(sc.s.size());
    i0_ = std::min(static_cast<int>(s0 / sc.ds_m), n - 1);
    const int i1 = std::min(n - 1, i0_ + static_cast<int>(std::ceil(window / sc.ds_m)));
    vdes_.resize(i1 - i0_ + 1);
    for (int i = i1; i >= i0_; --i) {
      double v = sc.speed_limit[i];
      for (const auto& [from, lim] : w_.limits)
        if (sc.s[i] >= from) v = lim;
      const double k = std::abs(sc.curvature[i]);
      if (k > 1e-9) v = std::min(v, std::sqrt(o.max_lateral_accel_mps2 / k));
      if (i < i1) {
        const double vn = vdes_[i + 1 - i0_];
        v = std::min(v, std::sqrt(vn * vn + 2 * o.anticipation_decel_mps2 * sc.ds_m));
      }
      vdes_[i - i0_] = v;
    }
  }

  const World& world() const { return w_; }

  double desired(double s) const {
    const double p = std::clamp(s / sc_.ds_m - i0_, 0.0, static_cast<double>(vdes_.size() - 1));
    const int j = std::min(static_cast<int>(p), static_cast<int>(vdes_.size()) - 2);
    if (j < 0) return vdes_[0];
    return vdes_[j] + (p - j) * (vdes_[j + 1] - vdes_[j]);
  }

  double accel(double s, double v) const {
    const DrivingScenarioOptions& o = sc_.opt;
    // The free-road term looks kPreviewS ahead: the IDM settles above a falling target (v / v0 ~ 1.1
    // at -1 m/s^2), and without the preview it would enter curves that much too fast.
    const double r = v / std::max(desired(s + kPreviewS * v), 0.1);
    double a = 1 - (r * r) * (r * r);
    double gap = kInf;
    for (double stop : leaders_) gap = std::min(gap, stop - s - kDrivingFrontLength);
    if (gap < kInf) {
      // Stationary leader: approach rate = v.
      const double ab = std::sqrt(o.accel_max_mps2 * o.decel_max_mps2);
      const double s_star = o.min_gap_m + std::max(0.0, v * o.headway_s + v * v / (2 * ab));
      const double q = s_star / std::max(gap, 0.1);
      a -= q * q;
    }
    return std::clamp(o.accel_max_mps2 * a, -o.decel_max_mps2, o.accel_max_mps2);
  }

  // One 0.1 s step of (road arc length, speed); positions advance along the lane path.
  void step(double& s, double& v) const {
    const double vn = std::max(0.0, v + kSubDt * accel(s, v));
    s = std::min(s + kSubDt * 0.5 * (v + vn) / path_at(sc_, w_, s).stretch, sc_.s.back());
    v = vn;
  }

 private:
  const DrivingScenario& sc_;
  World w_;
  std::vector<double> leaders_;
  int i0_ = 0;
  std::vector<double> vdes_;  // desired speed at samples i0_ .. i0_ + size - 1 (m/s)
};

void write_row(const DrivingScenario& sc, const World& w, double s, double v, double* row /*(5)*/) {
  const DrivingTask::Params tp;
  const PathPoint p = path_at(sc, w, s);
  row[0] = p.x;
  row[1] = p.y;
  row[2] = km::wrap_angle(p.heading);
  row[3] = v;
  row[4] = std::clamp(std::atan(tp.wheelbase * p.kappa), -tp.max_steering_angle, tp.max_steering_angle);
}

// The reference from road position s0 at speed v0; (s1, v1) get the state after the first 0.1 s.
void plan(const DrivingScenario& sc, double t, double s0, double v0, double* ref /*(41,5)*/, double* s1, double* v1) {
  const Planner p(sc, t, s0, v0);
  double s = s0, v = std::max(0.0, v0);
  for (int k = 0; k < kDrivingRefRows; ++k) {
    write_row(sc, p.world(), s, v, ref + 5 * k);
    if (k + 1 == kDrivingRefRows) break;
    p.step(s, v);
    if (k == 0 && s1) { *s1 = s; *v1 = v; }
    p.step(s, v);
  }
}

// Road: straight, then turns (clothoid in, arc, clothoid out) separated by straights. Curvature is
// continuous and piecewise linear; the heading stays within kMaxRoadTurn of the start, and radii are
// >= min_radius_m, so distant parts of the road never come close (projection stays unambiguous).
void build_road(Rng& rng, double length, DrivingScenario& sc) {
  const DrivingScenarioOptions& o = sc.opt;
  struct Piece {
    double length, k0, k1;
  };
  std::vector<Piece> pieces{{rng.uniform(40.0, 90.0), 0, 0}};
  double total = pieces[0].length, turned = 0;
  while (total < length) {
    const double kappa = 1.0 / rng.uniform(o.min_radius_m, o.max_radius_m);
    const double phi = rng.uniform(15.0, 75.0) * km::kPi / 180.0;
    double sign = rng.uniform() < 0.5 ? -1.0 : 1.0;
    if (std::abs(turned + sign * phi) > kMaxRoadTurn) sign = -sign;
    turned += sign * phi;
    const double lc = std::min(rng.uniform(10.0, 40.0), phi / kappa);  // each clothoid turns kappa * lc / 2
    const double la = phi / kappa - lc;
    pieces.push_back({lc, 0, sign * kappa});
    pieces.push_back({la, sign * kappa, sign * kappa});
    pieces.push_back({lc, sign * kappa, 0});
    pieces.push_back({rng.uniform(0.0, 100.0), 0, 0});
    total += 2 * lc + la + pieces.back().length;
  }
  const int n = static_cast<int>(std::ceil(length / sc.ds_m)) + 1;
  sc.s.resize(n);
  sc.curvature.resize(n);
  size_t p = 0;
  double p_start = 0;
  for (int i = 0; i < n; ++i) {
    sc.s[i] = i * sc.ds_m;
    while (p + 1 < pieces.size() && sc.s[i] > p_start + pieces[p].length) p_start += pieces[p++].length;
    const double u = pieces[p].length > 0 ? std::clamp((sc.s[i] - p_start) / pieces[p].length, 0.0, 1.0) : 0.0;
    sc.curvature[i] = pieces[p].k0 + u * (pieces[p].k1 - pieces[p].k0);
  }
  sc.x.assign(n, 0.0);
  sc.y.assign(n, 0.0);
  sc.heading.assign(n, rng.uniform(-km::kPi, km::kPi));
  for (int i = 0; i + 1 < n; ++i) {
    // Trapezoid on the (piecewise linear, continuous) curvature; midpoint heading for the position.
    sc.heading[i + 1] = sc.heading[i] + 0.5 * sc.ds_m * (sc.curvature[i] + sc.curvature[i + 1]);
    const double hm = 0.5 * (sc.heading[i] + sc.heading[i + 1]);
    sc.x[i + 1] = sc.x[i] + sc.ds_m * std::cos(hm);
    sc.y[i + 1] = sc.y[i] + sc.ds_m * std::sin(hm);
  }
  sc.speed_limit.resize(n);
  double seg_end = 0, lim = 0;
  for (int i = 0; i < n; ++i) {
    if (sc.s[i] >= seg_end) {
      seg_end = sc.s[i] + rng.uniform(150.0, 400.0);
      lim = rng.uniform(o.min_speed_limit_mps, o.max_speed_limit_mps);
    }
    sc.speed_limit[i] = lim;
  }
}

double posted_limit(const DrivingScenario& sc, double t, double s) {
  const int i = std::min(static_cast<int>(s / sc.ds_m), static_cast<int>(sc.s.size()) - 1);
  double v = sc.speed_limit[i];
  for (const DrivingEvent& e : sc.events)
    if (e.kind == DrivingEventKind::SpeedLimit && active(e, t) && s >= e.s_m) v = e.speed_mps;
  return v;
}

// How far (m, along the lane path) the plan at t from (s, v) travels in `seconds` (<= 8): a lane change
// ramps over this, so it takes lane_change_s even when the ego is speeding up.
double planned_distance(const DrivingScenario& sc, double t, double s, double v, double seconds) {
  double ref[kDrivingRefRows * 5];
  plan(sc, t, s, v, ref, nullptr, nullptr);
  const int rows = std::min(kDrivingRefRows - 1, static_cast<int>(std::lround(seconds / kDrivingRefDt)));
  double dist = 0;
  for (int j = 0; j < rows; ++j) dist += std::hypot(ref[5 * j + 5] - ref[5 * j], ref[5 * j + 6] - ref[5 * j + 1]);
  return dist;
}

int tick_at_or_after(double t) { return static_cast<int>(std::ceil(t / kDrivingSimDt + 0.5)); }

}  // namespace

const char* driving_event_name(DrivingEventKind kind) {
  switch (kind) {
    case DrivingEventKind::LaneChange: return "lane_change";
    case DrivingEventKind::StopLine: return "stop_line";
    case DrivingEventKind::Obstacle: return "obstacle";
    case DrivingEventKind::SpeedLimit: return "speed_limit";
  }
  return "?";
}

DrivingScenario make_driving_scenario(std::uint64_t seed, const DrivingScenarioOptions& opt) {
  MISO_CHECK(opt.duration_s > 0, "DrivingScenarioOptions.duration_s must be > 0, got ", opt.duration_s);
  MISO_CHECK(opt.lane_width_m > 0, "DrivingScenarioOptions.lane_width_m must be > 0");
  MISO_CHECK(opt.min_lanes >= 2 && opt.max_lanes >= opt.min_lanes,
             "DrivingScenarioOptions lanes: need 2 <= min_lanes <= max_lanes");
  MISO_CHECK(opt.min_events >= 0 && opt.max_events >= opt.min_events,
             "DrivingScenarioOptions events: need 0 <= min_events <= max_events");
  MISO_CHECK(opt.min_speed_limit_mps > 0 && opt.max_speed_limit_mps >= opt.min_speed_limit_mps,
             "DrivingScenarioOptions speed limits: need 0 < min <= max");
  // Lanes up to (max_lanes - 1) w to the left of the centerline must keep a positive radius, 1 - kappa d > 0.
  MISO_CHECK(opt.min_radius_m >= 2 * opt.max_lanes * opt.lane_width_m && opt.max_radius_m >= opt.min_radius_m,
             "DrivingScenarioOptions radii: need 2 * max_lanes * lane_width_m <= min_radius_m <= max_radius_m");
  MISO_CHECK(opt.accel_max_mps2 > 0 && opt.decel_max_mps2 > 0 && opt.anticipation_decel_mps2 > 0 &&
                 opt.max_lateral_accel_mps2 > 0 && opt.lane_change_s > 0,
             "DrivingScenarioOptions: accelerations and lane_change_s must be > 0");

  DrivingScenario sc;
  sc.seed = seed;
  sc.opt = opt;
  sc.lane_width_m = opt.lane_width_m;
  Rng rng(seed);
  sc.n_lanes = opt.min_lanes + rng.index(opt.max_lanes - opt.min_lanes + 1);
  sc.initial_lane = rng.index(sc.n_lanes);
  const double v_cap = opt.max_speed_limit_mps;
  // Long enough for the run, the last reference and the planner's look-ahead window behind it.
  const double braking = v_cap * v_cap / (2 * opt.anticipation_decel_mps2);
  build_road(rng, kStartS + (opt.duration_s + 8.0) * v_cap + braking + 150.0, sc);

  // Initial ego: on its lane, below the desired speed there.
  double s = kStartS, v = 0;
  {
    const Planner p(sc, 0.0, s, 0.0);
    v = rng.uniform(0.5, 1.0) * p.desired(s);
  }

  // The nominal run, placing events as it goes: an event drawn for tick k appears at (k - 0.5) * 0.1 s,
  // so the reference at tick k is the first to see it, and is placed relative to the nominal ego there.
  const int steps = static_cast<int>(std::lround(opt.duration_s / kDrivingSimDt));
  const int wanted = opt.min_events + rng.index(opt.max_events - opt.min_events + 1);
  int next_tick = tick_at_or_after(rng.uniform(opt.first_event_min_s, opt.first_event_max_s));
  int lane = sc.initial_lane;
  int holding = -1, release_tick = -1;  // the StopLine/Obstacle event not yet over, and when it ends
  double hold_s = 0;
  sc.nominal.resize(static_cast<size_t>(steps + 1) * 5);
  double ref[kDrivingRefRows * 5];
  for (int k = 0; k <= steps; ++k) {
    const double t = k * kDrivingSimDt;
    const bool fire = static_cast<int>(sc.events.size()) < wanted && k == next_tick &&
                      (k - 0.5) * kDrivingSimDt <= opt.duration_s - 1.0;  // none in the last second
    if (fire) {
      // Every event makes the same four draws, whatever its kind.
      const int kind = rng.index(kDrivingEventKinds);
      const double u1 = rng.uniform(), u2 = rng.uniform(), u3 = rng.uniform();
      DrivingEvent e;
      e.kind = static_cast<DrivingEventKind>(kind);
      e.time_s = (k - 0.5) * kDrivingSimDt;
      e.end_s = kInf;
      next_tick = -1;
      switch (e.kind) {
        case DrivingEventKind::LaneChange:
          e.from_lane = lane;
          e.lane = lane == 0 ? 1 : lane == sc.n_lanes - 1 ? lane - 1 : (u1 < 0.5 ? lane - 1 : lane + 1);
          e.s_m = s;
          e.length_m = std::max(planned_distance(sc, t, s, v, opt.lane_change_s), 15.0);
          lane = e.lane;
          next_tick = tick_at_or_after(e.time_s + opt.lane_change_s + 0.5 + 1.5 * u3);
          break;
        case DrivingEventKind::StopLine:
        case DrivingEventKind::Obstacle: {
          // Placed so that stopping takes a_req (a hard 2.0-2.8 m/s^2 for obstacles); the IDM's
          // early braking peaks at decel_max.
          const double a_req = e.kind == DrivingEventKind::StopLine ? 1.5 + 1.0 * u1 : 2.0 + 0.8 * u1;
          e.s_m = s + kDrivingFrontLength + std::max(opt.min_gap_m + v * v / (2 * a_req), 6.0);
          if (e.kind == DrivingEventKind::Obstacle) e.lane = lane;
          holding = static_cast<int>(sc.events.size());
          hold_s = 1.0 + 2.0 * u2;  // standing time before the light turns green / the object drives off
          break;
        }
        case DrivingEventKind::SpeedLimit: {
          // Up or down by 3-8 m/s. A raise the plan would not feel (curves, a lower limit or a stop
          // ahead govern it) becomes a drop below the plan's top speed (down to half of it, which may
          // be under min_speed_limit_mps), so the plan always changes.
          e.s_m = std::max(0.0, s - 50.0);  // from behind the ego, so a lagging ego is inside it too
          double base[kDrivingRefRows * 5];
          plan(sc, t, s, v, base, nullptr, nullptr);
          double v_top = 0;
          for (int j = 0; j < kDrivingRefRows; ++j) v_top = std::max(v_top, base[5 * j + 3]);
          const double delta = 3.0 + 5.0 * u2;
          e.speed_mps = std::min(opt.max_speed_limit_mps, posted_limit(sc, t, s) + delta);
          bool raise = u1 < 0.5 && e.speed_mps > posted_limit(sc, t, s);
          if (raise) {
            sc.events.push_back(e);
            plan(sc, t, s, v, ref, nullptr, nullptr);
            sc.events.pop_back();
            double moved = 0;
            for (int j = 0; j < kDrivingRefRows; ++j)
              moved = std::max(moved, std::hypot(ref[5 * j] - base[5 * j], ref[5 * j + 1] - base[5 * j + 1]));
            raise = moved > 2.0;
          }
          if (!raise) e.speed_mps = std::max(0.5 * v_top, v_top - delta);
          next_tick = tick_at_or_after(e.time_s + 2.0 + 2.0 * u3);
          break;
        }
      }
      sc.events.push_back(e);
    }
    // A hold ends hold_s after the nominal ego stops; the next event follows 1.5-3 s later.
    if (holding >= 0 && release_tick < 0 && v < kStoppedMps)
      release_tick = k + static_cast<int>(std::lround(hold_s / kDrivingSimDt));
    if (holding >= 0 && k == release_tick) {
      sc.events[holding].end_s = (k - 0.5) * kDrivingSimDt;
      next_tick = k + static_cast<int>(std::lround((1.5 + 1.5 * rng.uniform()) / kDrivingSimDt));
      holding = release_tick = -1;
    }
    double s1 = s, v1 = v;
    plan(sc, t, s, v, ref, &s1, &v1);
    std::copy(ref, ref + 5, sc.nominal.begin() + 5 * k);
    if (k == 0) std::copy(ref, ref + 5, sc.x0.begin());
    s = s1;
    v = v1;
  }
  return sc;
}

DrivingRoadPoint driving_project(const DrivingScenario& sc, double x, double y) {
  // Nearest sample over the whole road (build_road keeps distant parts apart), then Newton on
  // f(s) = (p - c(s)) . t(s), which path_at's c(s) + d n(s) solves exactly.
  const int n = static_cast<int>(sc.s.size());
  int best = 0;
  double best_d2 = kInf;
  for (int i = 0; i < n; ++i) {
    const double dx = x - sc.x[i], dy = y - sc.y[i], d2 = dx * dx + dy * dy;
    if (d2 < best_d2) { best_d2 = d2; best = i; }
  }
  double s = sc.s[best], d = 0;
  for (int it = 0; it < 4; ++it) {
    const Center c = center_at(sc, s);
    const double ch = std::cos(c.heading), sh = std::sin(c.heading), dx = x - c.x, dy = y - c.y;
    d = -dx * sh + dy * ch;
    s = std::clamp(s + (dx * ch + dy * sh) / std::max(1 - c.kappa * d, 0.1), 0.0, sc.s[n - 1]);
  }
  return {s, d};
}

void driving_reference(const DrivingScenario& sc, double t, const double* ego /*(5)*/, double* ref /*(41,5)*/) {
  MISO_CHECK(!sc.s.empty(), "driving_reference: empty scenario (use make_driving_scenario)");
  MISO_CHECK(std::isfinite(t), "driving_reference: t must be finite");
  for (int i = 0; i < 5; ++i) MISO_CHECK(std::isfinite(ego[i]), "driving_reference: ego[", i, "] is not finite");
  plan(sc, t, driving_project(sc, ego[0], ego[1]).s, ego[3], ref, nullptr, nullptr);
}

void sample_driving_problem(std::uint64_t seed, double* x0 /*(5)*/, double* ref /*(41,5)*/) {
  const DrivingScenario sc = make_driving_scenario(seed);
  Rng rng(splitmix64(seed) ^ 0xD1B54A32D192ED03ULL);  // a stream apart from the scenario's
  const int steps = static_cast<int>(sc.nominal.size() / 5) - 1;
  const int k = rng.index(steps);
  const double* z = sc.nominal.data() + 5 * k;
  const double lat = rng.uniform(-0.5, 0.5), dh = rng.uniform(-0.1, 0.1);
  const double vs = rng.uniform(-0.1, 0.1), vo = rng.uniform(-0.5, 0.5), dd = rng.uniform(-0.05, 0.05);
  const DrivingTask::Params tp;
  x0[0] = z[0] - lat * std::sin(z[2]);
  x0[1] = z[1] + lat * std::cos(z[2]);
  x0[2] = km::wrap_angle(z[2] + dh);
  x0[3] = std::max(0.0, z[3] * (1 + vs) + vo);
  x0[4] = std::clamp(z[4] + dd, -tp.max_steering_angle, tp.max_steering_angle);
  driving_reference(sc, k * kDrivingSimDt, x0, ref);
}

}  // namespace miso::host
