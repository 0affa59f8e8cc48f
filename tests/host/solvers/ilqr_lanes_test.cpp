// Tests of miso/solvers/ilqr_lanes.hpp, miso/solvers/lanes.hpp and kernels/common/lanes.hpp: each lane of a group equals the
// float solve of its candidate alone, bit for bit, on sampled driving problems (both compilations:
// baseline and AVX2 where the CPU has it), with partial groups, diverging lanes and a passed
// deadline; km::'s functions on Lanes equal their float overloads on edge values; and miso::solve,
// which groups the candidates of a batch into lanes, equals ilqr_solve candidate by candidate.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "common/driving_problems.hpp"
#include "kernels/common/lanes.hpp"
#include "kernels/tasks/cartpole.hpp"
#include "kernels/tasks/driving.hpp"
#include "miso/error.hpp"
#include "miso/solve.hpp"
#include "miso/solvers/ilqr.hpp"
#include "miso/solvers/ilqr_lanes.hpp"
#include "miso/solvers/lanes.hpp"

namespace miso {
namespace {

constexpr int NX = DrivingTask::NX, NU = DrivingTask::NU, H = DrivingTask::H, W = host::kLanes;
using L = km::Lanes<W>;

//! Equal bits, or both NaN (a NaN's payload is not part of the contract).
bool same(float a, float b) { return (std::isnan(a) && std::isnan(b)) || std::memcmp(&a, &b, sizeof a) == 0; }

std::vector<host::LaneKernels> kernels_here() {
  std::vector<host::LaneKernels> k{host::LaneKernels::Generic};
  if (host::best_lane_kernels() == host::LaneKernels::Avx2) k.push_back(host::LaneKernels::Avx2);
  else std::cout << "[ lanes ] this CPU has no AVX2: only the baseline compilation is compared\n";
  return k;
}

// ---------------------------------------------------------------------------------------------
// 1. km:: on Lanes, lane by lane against the float overloads.

std::vector<float> edge_values() {
  const float pi = static_cast<float>(km::kPi), inf = std::numeric_limits<float>::infinity();
  std::vector<float> v{0.0f, -0.0f, 1.0f, -1.0f, pi, -pi, 2 * pi, -2 * pi, 3 * pi, 1e-3f, -1e-3f, 0.01f, -0.01f,
                       0.5f, -0.5f, 3.0f, -3.0f, 1.047197f, -1.047197f, 1e6f, -1e6f, 3e38f, -3e38f, inf, -inf,
                       std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::denorm_min()};
  // The neighbours of each bound and of +-pi, where rounding decides.
  for (float b : {pi, -pi, 0.01f, -0.01f, 0.5f, -0.5f, 3.0f, -3.0f, 1.047197f, -1.047197f, 2 * pi, -2 * pi})
    for (float d : {-inf, inf}) {
      float x = b;
      for (int s = 0; s < 3; ++s) v.push_back(x = std::nextafter(x, d));
    }
  std::mt19937_64 g(5);
  std::uniform_real_distribution<float> u(-40.0f, 40.0f);
  for (int i = 0; i < 400; ++i) v.push_back(u(g));
  while (v.size() % W) v.push_back(0.25f);
  return v;
}

template <class FL, class FS>
void expect_lanes_equal_floats(const char* name, FL on_lanes, FS on_float) {
  const std::vector<float> v = edge_values();
  for (size_t at = 0; at < v.size(); at += W) {
    L a;
    for (int l = 0; l < W; ++l) a.set(l, v[at + l]);
    const L r = on_lanes(a);
    for (int l = 0; l < W; ++l)
      ASSERT_TRUE(same(r[l], on_float(v[at + l]))) << name << "(" << v[at + l] << "): lanes " << r[l] << ", float "
                                                   << on_float(v[at + l]);
  }
}

TEST(Lanes, KmFunctionsEqualTheirFloatOverloadsLaneByLane) {
  expect_lanes_equal_floats("wrap_angle", [](const L& a) { return km::wrap_angle(a); },
                            [](float x) { return km::wrap_angle(x); });
  for (double lo_hi : {3.0, 0.5, 1.047197, 0.01, 1e-40})
    expect_lanes_equal_floats("clamp", [&](const L& a) { return km::clamp(a, -lo_hi, lo_hi); },
                              [&](float x) { return km::clamp(x, -lo_hi, lo_hi); });
  expect_lanes_equal_floats("clamp", [&](const L& a) { return km::clamp(a, 0.0, 2.0); },
                            [&](float x) { return km::clamp(x, 0.0, 2.0); });
  for (double m : {0.01, 0.5, 0.0})
    expect_lanes_equal_floats("floor_magnitude", [&](const L& a) { return km::floor_magnitude(a, m); },
                              [&](float x) { return km::floor_magnitude(x, m); });
  expect_lanes_equal_floats("abs", [](const L& a) { return km::abs(a); }, [](float x) { return km::abs(x); });
  expect_lanes_equal_floats("sin", [](const L& a) { return km::sin(a); }, [](float x) { return km::sin(x); });
  expect_lanes_equal_floats("cos", [](const L& a) { return km::cos(a); }, [](float x) { return km::cos(x); });
  expect_lanes_equal_floats("tan", [](const L& a) { return km::tan(a); }, [](float x) { return km::tan(x); });
  // Arithmetic and constants: S(c) rounds c to float as the float code does; -0 survives.
  expect_lanes_equal_floats("a*c/d-e", [](const L& a) { return (a * L(0.2) / L(3.089) - L(-0.0)) + -a; },
                            [](float x) { return (x * float(0.2) / float(3.089) - float(-0.0)) + -x; });
  EXPECT_TRUE(std::signbit(L(-0.0)[3]));
}

// ---------------------------------------------------------------------------------------------
// 2. A group against the float solve of each candidate alone.

struct Candidate {
  std::vector<float> x0, ref, u;
};

//! Sampled driving problems and initial controls: the sampler's (zero or smooth), or uniform noise
//! 1.5x past the control box so the clipping acts.
std::vector<Candidate> sample_candidates(int n, std::uint64_t seed) {
  const DrivingTask::Params p{};
  test::TestRng rng(seed);
  std::vector<Candidate> c(n);
  for (auto& k : c) {
    const test::DrivingProblem pr = test::sample_driving_problem(rng, p);
    k.x0.assign(pr.x0, pr.x0 + NX);
    k.ref.assign(pr.ref, pr.ref + (H + 1) * NX);
    k.u.assign(pr.u0, pr.u0 + H * NU);
    if (rng.uniform() < 0.4)
      for (int t = 0; t < H; ++t) {
        k.u[t * NU + 0] = float(rng.uniform(-4.5, 4.5));
        k.u[t * NU + 1] = float(rng.uniform(-0.75, 0.75));
      }
  }
  return c;
}

struct Solved {
  std::vector<float> u, x;
  float cost = 0;
  int iterations = 0;
};

Solved solve_alone(const Candidate& c, const IlqrOptions& opt) {
  Solved s{c.u, std::vector<float>((H + 1) * NX), 0, 0};
  s.iterations = host::ilqr_solve<DrivingTask, float>(DrivingTask::Params{}, opt, {}, c.x0.data(), c.ref.data(),
                                                      s.u.data(), s.x.data(), &s.cost);
  return s;
}

std::vector<Solved> solve_group(const std::vector<Candidate>& c, size_t first, int n, const IlqrOptions& opt,
                                host::LaneKernels k, const host::Deadline& deadline = {}) {
  std::vector<Solved> s(n);
  const float *x0[W], *ref[W];
  float *u[W], *x[W], cost[W];
  for (int l = 0; l < n; ++l) {
    s[l].u = c[first + l].u;
    s[l].x.assign((H + 1) * NX, 0.0f);
    x0[l] = c[first + l].x0.data();
    ref[l] = c[first + l].ref.data();
    u[l] = s[l].u.data();
    x[l] = s[l].x.data();
  }
  const int it = host::ilqr_solve_lanes<DrivingTask>(DrivingTask::Params{}, opt, deadline, n, x0, ref, u, x, cost, k);
  for (int l = 0; l < n; ++l) {
    s[l].cost = cost[l];
    s[l].iterations = it;
  }
  return s;
}

void expect_same(const Solved& a, const Solved& e, const std::string& what) {
  ASSERT_EQ(a.iterations, e.iterations) << what;
  ASSERT_TRUE(same(a.cost, e.cost)) << what << ": cost " << a.cost << " vs " << e.cost;
  for (size_t i = 0; i < e.u.size(); ++i) ASSERT_TRUE(same(a.u[i], e.u[i])) << what << ": u[" << i << "]";
  for (size_t i = 0; i < e.x.size(); ++i) ASSERT_TRUE(same(a.x[i], e.x[i])) << what << ": x[" << i << "]";
}

TEST(IlqrLanes, EachLaneEqualsTheFloatSolveAloneBitForBit) {
  const std::vector<Candidate> c = sample_candidates(8 * 60, 31);
  for (host::LaneKernels k : kernels_here())
    for (int iterations : {1, 2, 5}) {
      IlqrOptions opt;
      opt.iterations = iterations;
      for (size_t first = 0; first + W <= c.size(); first += W) {
        const auto s = solve_group(c, first, W, opt, k);
        for (int l = 0; l < W; ++l)
          expect_same(s[l], solve_alone(c[first + l], opt),
                      std::string(k == host::LaneKernels::Avx2 ? "avx2" : "generic") + ", " +
                          std::to_string(iterations) + " it, candidate " + std::to_string(first + l));
      }
    }
}

TEST(IlqrLanes, PartialGroupsAndOtherTrustRegionsToo) {
  const std::vector<Candidate> c = sample_candidates(40, 32);
  IlqrOptions opt;
  opt.iterations = 3;
  opt.state_trust_region = {0.5, 2.0, 1.0, 3.0, 0.25};
  opt.input_trust_region = {4.0, 0.5};
  for (host::LaneKernels k : kernels_here())
    for (int n = 1; n <= W; ++n) {
      const auto s = solve_group(c, n, n, opt, k);
      for (int l = 0; l < n; ++l) expect_same(s[l], solve_alone(c[n + l], opt), "n " + std::to_string(n));
    }
}

// A lane whose input is NaN or huge diverges on its own: the float solve of it gives the same
// (non-finite) result, and the other lanes are untouched.
TEST(IlqrLanes, ADivergingLaneLeavesTheOthersAlone) {
  std::vector<Candidate> c = sample_candidates(W, 33);
  c[2].u[7] = std::numeric_limits<float>::quiet_NaN();
  c[5].x0[3] = 3e38f;
  IlqrOptions opt;
  opt.iterations = 2;
  for (host::LaneKernels k : kernels_here()) {
    const auto s = solve_group(c, 0, W, opt, k);
    for (int l = 0; l < W; ++l) expect_same(s[l], solve_alone(c[l], opt), "lane " + std::to_string(l));
    EXPECT_TRUE(std::isnan(s[2].cost));
    EXPECT_FALSE(std::isfinite(s[5].cost));
    EXPECT_TRUE(std::isfinite(s[0].cost));
  }
}

TEST(IlqrLanes, APassedDeadlineStopsTheGroupAfterOneIteration) {
  const std::vector<Candidate> c = sample_candidates(W, 34);
  IlqrOptions opt;
  opt.iterations = 20;
  host::Deadline passed;
  passed.active = true;  // at = the clock's epoch: long past
  const auto s = solve_group(c, 0, W, opt, host::LaneKernels::Generic, passed);
  opt.iterations = 1;
  for (int l = 0; l < W; ++l) expect_same(s[l], solve_alone(c[l], opt), "lane " + std::to_string(l));
}

TEST(IlqrLanes, BadArgumentsAreRefused) {
  std::vector<Candidate> c = sample_candidates(1, 35);
  const float* x0[W] = {c[0].x0.data()};
  const float* ref[W] = {c[0].ref.data()};
  float* u[W] = {c[0].u.data()};
  std::vector<float> xs((H + 1) * NX);
  float* x[W] = {xs.data()};
  float cost[W];
  const DrivingTask::Params p{};
  IlqrOptions opt;
  for (int n : {0, W + 1})
    EXPECT_THROW(host::ilqr_solve_lanes<DrivingTask>(p, opt, {}, n, x0, ref, u, x, cost), Error) << n;
  EXPECT_THROW(host::ilqr_solve_lanes<DrivingTask>(p, opt, {}, 2, x0, ref, u, x, cost), Error);  // lane 1 null
  opt.state_trust_region = {1.0, 2.0};  // wrong length
  EXPECT_THROW(host::ilqr_solve_lanes<DrivingTask>(p, opt, {}, 1, x0, ref, u, x, cost), Error);
  static_assert(host::runs_on_lanes<DrivingTask>::value, "driving declares kRunsOnLanes");
  static_assert(!host::runs_on_lanes<CartpoleTask>::value, "cart-pole branches on values: no lanes");
}

// The rollout on lanes (the batch driver's initial rollouts) against the float rollout, with
// aliasing u and u_applied as the driver does not, and partial groups.
TEST(RolloutLanes, EachLaneEqualsTheFloatRollout) {
  const std::vector<Candidate> c = sample_candidates(8 * 20, 37);
  const DrivingTask::Params p{};
  for (host::LaneKernels k : kernels_here())
    for (int n : {8, 5, 1})
      for (size_t first = 0; first + n <= c.size(); first += n) {
        std::vector<std::vector<float>> ua(n, std::vector<float>(H * NU)), x(n, std::vector<float>((H + 1) * NX));
        const float *x0s[W], *refs[W], *us[W];
        float *uas[W], *xs[W], J[W];
        for (int l = 0; l < n; ++l) {
          x0s[l] = c[first + l].x0.data();
          refs[l] = c[first + l].ref.data();
          us[l] = c[first + l].u.data();
          uas[l] = ua[l].data();
          xs[l] = x[l].data();
        }
        host::rollout_lanes<DrivingTask>(p, n, x0s, refs, us, uas, xs, J, k);
        for (int l = 0; l < n; ++l) {
          std::vector<float> eu(H * NU), ex((H + 1) * NX);
          const float eJ = host::rollout<DrivingTask, float>(p, x0s[l], refs[l], us[l], eu.data(), ex.data());
          ASSERT_TRUE(same(J[l], eJ)) << "candidate " << first + l;
          for (int i = 0; i < H * NU; ++i) ASSERT_TRUE(same(ua[l][i], eu[i])) << "u[" << i << "]";
          for (int i = 0; i < (H + 1) * NX; ++i) ASSERT_TRUE(same(x[l][i], ex[i])) << "x[" << i << "]";
        }
        if (first > 24) break;  // partial groups: a few suffice
      }
}

// ---------------------------------------------------------------------------------------------
// 3. miso::solve groups the batch's candidates into lanes: still the float solve of each alone.

// K = 11: 33 candidates, groups that span problems and one left to solve alone; K = 13: 39, a partial
// last group. Single mode refines B = 3 candidates: a partial group, or one at a time.
class IlqrLanesSolve : public ::testing::TestWithParam<int> {};

TEST_P(IlqrLanesSolve, EqualsEachCandidateSolvedAloneInBothModes) {
  const int B = 3, K = GetParam();
  const std::vector<Candidate> c = sample_candidates(B * K, 36 + K);
  ProblemBatch<float> pb;
  pb.task = "driving";
  pb.B = B;
  std::vector<float> cands;
  for (int b = 0; b < B; ++b) {
    pb.x0.insert(pb.x0.end(), c[b * K].x0.begin(), c[b * K].x0.end());
    pb.reference.insert(pb.reference.end(), c[b * K].ref.begin(), c[b * K].ref.end());
    for (int k = 0; k < K; ++k) cands.insert(cands.end(), c[b * K + k].u.begin(), c[b * K + k].u.end());
  }
  SolverOptions o;
  o.optimizer = Optimizer::Ilqr;
  o.ilqr.iterations = 2;
  for (Mode mode : {Mode::Multiple, Mode::Single}) {
    const SolveResult<float> r = solve<float>(pb, cands.data(), K, o, mode);
    for (int b = 0; b < B; ++b)
      for (int k = 0; k < K; ++k) {
        const size_t i = static_cast<size_t>(b) * K + k;
        if (mode == Mode::Single && k != r.selected[b]) continue;
        Candidate alone{c[b * K].x0, c[b * K].ref, c[i].u};
        const Solved e = solve_alone(alone, o.ilqr);
        Solved a{std::vector<float>(r.controls.begin() + i * H * NU, r.controls.begin() + (i + 1) * H * NU),
                 std::vector<float>(r.states.begin() + i * (H + 1) * NX, r.states.begin() + (i + 1) * (H + 1) * NX),
                 r.cost[i], r.iterations[i]};
        ASSERT_FALSE(r.diverged[i]);
        expect_same(a, e, std::string(mode == Mode::Single ? "single" : "multiple") + ", candidate " + std::to_string(i));
      }
  }
}

INSTANTIATE_TEST_SUITE_P(Batches, IlqrLanesSolve, ::testing::Values(11, 13));

}  // namespace
}  // namespace miso
