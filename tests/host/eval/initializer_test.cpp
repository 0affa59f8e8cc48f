// The initializer table (miso/initializer.hpp): a user-defined initializer registers like a task and
// evaluates like a built-in, an unknown name fails listing the registered ones, and inconsistent
// entries are refused. Its own executable: it registers initializers, which the EvalAll suite's
// "every method" would then include.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "miso/error.hpp"
#include "miso/evaluate.hpp"
#include "miso/initializer.hpp"

namespace miso {
namespace {

EvalOptions small_eval(Setting s, Mode m, std::vector<std::string> methods) {
  EvalOptions o;
  o.task = "cartpole";
  o.setting = s;
  o.mode = m;
  o.methods = std::move(methods);
  o.K = 3;
  o.episodes = 2;
  o.steps = 5;
  o.online = online_preset(o.task, default_optimizer(o.task));
  o.oracle = oracle_preset(o.task, default_optimizer(o.task));
  o.progress = false;
  return o;
}

// The user's initializers, registered once per process.
void register_user_initializers() {
  static const bool done = [] {
    InitializerEntry zero;  // one all-zero sequence, and the warm start as candidate 0
    zero.name = "user-zero-star";
    zero.description = "zero controls + the warm start";
    zero.proposes = CandidateCount::One;
    zero.with_warm_start = true;
    zero.make = [](const InitializerSetup& s) -> Proposer {
      const size_t per = static_cast<size_t>(s.shape.horizon) * s.shape.nu;
      return [per](const InitializerInput& in) { return std::vector<float>(in.B * per, 0.f); };
    };
    register_initializer(zero);

    InitializerEntry perturb;  // warm-start-perturb rebuilt from the public helpers
    perturb.name = "user-perturb";
    perturb.proposes = CandidateCount::K;
    perturb.make = [](const InitializerSetup& s) -> Proposer {
      return [s](const InitializerInput& in) {
        const std::vector<float> ws(in.ws_controls, in.ws_controls + static_cast<size_t>(in.B) * s.shape.horizon * s.shape.nu);
        return tile_with_noise(ws, in, s.K, s.shape.horizon, s.shape.nu, s.perturb_sigma, s.seed);
      };
    };
    register_initializer(perturb);

    InitializerEntry wrong;  // says K, returns one
    wrong.name = "user-wrong-size";
    wrong.make = [](const InitializerSetup& s) -> Proposer {
      const size_t per = static_cast<size_t>(s.shape.horizon) * s.shape.nu;
      return [per](const InitializerInput& in) { return std::vector<float>(in.B * per, 0.f); };
    };
    register_initializer(wrong);
    return true;
  }();
  (void)done;
}

TEST(Initializers, BuiltinTableIsThePapersMethodsInOrder) {
  const std::vector<std::string> builtins{"warm-start",   "warm-start-perturb", "regression",    "regression-perturb",
                                          "multi-output", "ensemble",           "miso-pd",       "miso-wta",
                                          "miso-mix",     "miso-pd-star",       "miso-wta-star", "miso-mix-star",
                                          "oracle"};
  const auto names = registered_initializer_names();
  ASSERT_GE(names.size(), builtins.size());
  EXPECT_EQ(builtin_initializer_names(), builtins);
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.begin() + builtins.size()), builtins);
  EXPECT_EQ(initializer_candidates(find_initializer("warm-start"), 32), 1);
  EXPECT_EQ(initializer_candidates(find_initializer("regression"), 32), 1);
  EXPECT_EQ(initializer_candidates(find_initializer("miso-wta"), 32), 32);
  EXPECT_EQ(initializer_candidates(find_initializer("miso-wta-star"), 32), 33);
  EXPECT_EQ(find_initializer("miso-wta-star").model, "miso-wta");
  EXPECT_TRUE(find_initializer("warm-start-perturb").model.empty());
  EXPECT_TRUE(find_initializer("oracle").oracle_budget);
}

TEST(Initializers, UserInitializerEvaluatesLikeABuiltin) {
  register_user_initializers();
  const auto names = method_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "user-zero-star"), names.end());
  for (Setting s : {Setting::OneOff, Setting::Sequential})
    for (Mode m : {Mode::Single, Mode::Multiple}) {
      const EvalReport rep = run_eval(small_eval(s, m, {"warm-start", "user-zero-star"}));
      ASSERT_EQ(rep.rows.size(), 2u);
      const EvalRow& row = rep.rows[1];
      EXPECT_EQ(row.method, "user-zero-star");
      EXPECT_EQ(row.K, 2);  // one proposal + the warm start
      EXPECT_TRUE(std::isfinite(row.mean));
      EXPECT_EQ(row.n, s == Setting::OneOff ? 2 * 5 : 2);
      if (m == Mode::Multiple) EXPECT_EQ(row.share_not_worse_than_warm_start, 1.0);  // the MISO* guarantee
    }
}

TEST(Initializers, UserInitializerFromThePublicHelpersMatchesTheBuiltinBitForBit) {
  register_user_initializers();
  for (Setting s : {Setting::OneOff, Setting::Sequential}) {
    const EvalReport rep = run_eval(small_eval(s, Mode::Multiple, {"warm-start-perturb", "user-perturb"}));
    ASSERT_EQ(rep.rows.size(), 2u);
    EXPECT_EQ(rep.rows[0].K, rep.rows[1].K);
    EXPECT_EQ(rep.rows[0].values, rep.rows[1].values);
    EXPECT_EQ(rep.rows[0].argmin_frequency, rep.rows[1].argmin_frequency);
  }
}

TEST(Initializers, UnknownNameFailsListingTheRegisteredOnes) {
  register_user_initializers();
  try {
    run_eval(small_eval(Setting::OneOff, Mode::Single, {"warm-start", "no-such-method"}));
    FAIL() << "no error for an unknown method";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("'no-such-method'"), std::string::npos) << what;
    for (const std::string& name : registered_initializer_names())
      EXPECT_NE(what.find(name), std::string::npos) << name << " missing from: " << what;
  }
  EXPECT_THROW(find_initializer("miso-wta-starr"), Error);
  EXPECT_FALSE(has_initializer("no-such-method"));
}

TEST(Initializers, WrongCandidateCountIsAnErrorNamingTheInitializer) {
  register_user_initializers();
  try {
    run_eval(small_eval(Setting::OneOff, Mode::Single, {"user-wrong-size"}));
    FAIL() << "no error for a proposer of the wrong size";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("user-wrong-size"), std::string::npos) << e.what();
  }
}

TEST(Initializers, InconsistentEntriesAreRefused) {
  register_user_initializers();
  auto maker = [](const InitializerSetup&) -> Proposer { return [](const InitializerInput&) { return std::vector<float>(); }; };
  InitializerEntry e;
  e.name = "user-zero-star";  // taken
  e.make = maker;
  EXPECT_THROW(register_initializer(e), Error);
  e.name = "";
  EXPECT_THROW(register_initializer(e), Error);
  e.name = "Bad Name";
  EXPECT_THROW(register_initializer(e), Error);
  e.name = "user-no-maker";
  e.make = nullptr;  // proposes K with neither a maker nor a model
  EXPECT_THROW(register_initializer(e), Error);
  e.proposes = CandidateCount::None;  // proposes nothing without the warm start
  EXPECT_THROW(register_initializer(e), Error);
  e.with_warm_start = true;
  e.make = maker;  // proposes nothing but has a maker
  EXPECT_THROW(register_initializer(e), Error);
  EXPECT_FALSE(has_initializer("user-no-maker"));
}

}  // namespace
}  // namespace miso
