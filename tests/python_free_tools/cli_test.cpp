// The `miso` binary as a user runs it: sample -> solve -> rollout -> datagen -> eval work and write
// their files; bad input exits non-zero with a message naming the field, and leaves no output file.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

#include "host/io/safetensors.hpp"

namespace {

std::string tmp(const std::string& n) { return ::testing::TempDir() + "/cli_" + n; }

// Runs a shell command; returns the exit status and fills out with stdout+stderr.
int sh(const std::string& command, std::string* out = nullptr) {
  static int calls = 0;  // ctest runs the tests of this file as parallel processes: one log per call
  const std::string log = tmp("log_" + std::to_string(::getpid()) + "_" + std::to_string(calls++) + ".txt");
  const int rc = std::system((command + " > " + log + " 2>&1").c_str());
  if (out) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
// Runs miso with args.
int run(const std::string& args, std::string* out = nullptr) { return sh(std::string(MISO_BIN) + " " + args, out); }

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// The optimizer table's fourth row through `miso solve`: CEM's flags, its errors naming the flag,
// the optimizers listed in --help and in the unknown-optimizer error.
TEST(Cli, SolveWithCem) {
  ASSERT_EQ(run("sample-problems --task reacher --count 2 --seed 3 --out " + tmp("cem_p.json")), 0);
  const std::string solve = "solve --task reacher --problems " + tmp("cem_p.json") + " --out " + tmp("cem_o.json") +
                            " --optimizer cem --mode multiple";
  ASSERT_EQ(run(solve + " --iters 3 --samples 12 --elite-fraction 0.25 --momentum 0.3 --init-std 0.2,0.2 --seed 9"), 0);
  std::ifstream in(tmp("cem_o.json"));
  const auto o = nlohmann::json::parse(in);
  ASSERT_EQ(o["problems"].size(), 2u);
  EXPECT_EQ(o["problems"][0]["iterations"], 3);
  EXPECT_EQ(o["problems"][0]["controls"].size(), 10u);
  std::string text;
  EXPECT_EQ(run(solve + " --momentum 1.5", &text), 2);
  EXPECT_NE(text.find("--momentum: cem momentum must be in [0, 1]"), std::string::npos) << text;
  EXPECT_EQ(run(solve + " --elite-fraction 0", &text), 2);
  EXPECT_NE(text.find("--elite-fraction: cem elite_fraction"), std::string::npos) << text;
  EXPECT_EQ(run(solve + " --init-std 0.1", &text), 2);
  EXPECT_NE(text.find("--init-std: cem init_std needs one value per control dimension (2)"), std::string::npos) << text;
  EXPECT_NE(run("solve --task reacher --problems " + tmp("cem_p.json") + " --out " + tmp("cem_o.json") + " --optimizer sqp", &text), 0);
  EXPECT_NE(text.find("box-ddp, mppi, ilqr, cem"), std::string::npos) << text;
  EXPECT_EQ(run("solve --help", &text), 0);
  EXPECT_NE(text.find("cross-entropy method"), std::string::npos) << text;
}

TEST(Cli, SampleSolveRolloutDatagenEval) {
  ASSERT_EQ(run("sample-problems --task driving --count 3 --seed 5 --out " + tmp("p.json")), 0);
  ASSERT_EQ(run("solve --task driving --problems " + tmp("p.json") + " --out " + tmp("o.json") + " --mode multiple --iters 3"), 0);
  std::ifstream in(tmp("o.json"));
  const auto o = nlohmann::json::parse(in);
  ASSERT_EQ(o["problems"].size(), 3u);
  EXPECT_EQ(o["problems"][0]["iterations"], 3);
  EXPECT_EQ(o["problems"][0]["controls"].size(), 40u);
  EXPECT_EQ(o["problems"][0]["states"].size(), 41u);
  std::string text;
  ASSERT_EQ(run("rollout --task cartpole --episodes 3 --seed 7 --json " + tmp("r.json"), &text), 0);
  EXPECT_NE(text.find("mean cost"), std::string::npos) << text;
  for (const char* leftover : {"d.safetensors", "d.safetensors.partial", "d.safetensors.partial.json"})
    std::remove(tmp(leftover).c_str());
  ASSERT_EQ(run("datagen --task toy --episodes 4 --out " + tmp("d.safetensors")), 0);
  EXPECT_TRUE(exists(tmp("d.safetensors")));
  ASSERT_EQ(run("eval --task cartpole --methods warm-start,warm-start-perturb,oracle --K 4 --episodes 2 --json " + tmp("e.json"), &text), 0);
  EXPECT_NE(text.find("warm-start-perturb"), std::string::npos) << text;
}

TEST(Cli, BadInputExitsNonZeroNamingTheField) {
  struct Case { std::string doc, needle; };
  const std::vector<Case> cases = {
      {R"({"task": "cartpole", "problems": [{"state": [0, 0, 0], "goal": [0, 0, 0, 0]}]})", "problems[0].state has 3 entries, expected 4"},
      {R"({"task": "cartpole", "problems": [{"state": [0, 0, null, 0], "goal": [0, 0, 0, 0]}]})", "problems[0].state[2] must be a number"},
      {R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [0, 0, 0, 0], "candidates": [[1, 2]]}]})", "candidates[0] has 2 rows, expected 9"},
      {R"({"task": "boat", "problems": []})", "unknown task 'boat'"},
      {R"({"task": "cartpole", "problems": [)", "malformed JSON"},
  };
  for (const auto& c : cases) {
    write(tmp("bad_" + std::to_string(::getpid()) + ".json"), c.doc);
    std::remove(tmp("never.json").c_str());
    std::string text;
    EXPECT_EQ(run("solve --task cartpole --problems " + tmp("bad_" + std::to_string(::getpid()) + ".json") + " --out " + tmp("never.json"), &text), 2) << c.doc;
    EXPECT_NE(text.find(c.needle), std::string::npos) << "expected '" << c.needle << "' in: " << text;
    EXPECT_FALSE(exists(tmp("never.json")));
  }
  write(tmp("ok.json"), R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [1, 0, 0, 0]}]})");
  std::string text;
  EXPECT_NE(run("solve --task cartpole --problems " + tmp("ok.json") + " --out " + tmp("never.json") + " --optimizer sqp", &text), 0);
  EXPECT_NE(text.find("unknown optimizer 'sqp'"), std::string::npos) << text;
  EXPECT_NE(run("solve --task cartpole --problems " + tmp("ok.json") + " --out " + tmp("never.json") + " --iters 0", &text), 0);
  EXPECT_NE(text.find("--iters: box-ddp iterations must be >= 1"), std::string::npos) << text;
  EXPECT_NE(run("solve --task driving --problems " + tmp("ok.json") + " --out " + tmp("never.json"), &text), 0);
  EXPECT_NE(text.find("does not match the file's task"), std::string::npos) << text;
  EXPECT_NE(run("datagen --task cartpole --seed-range 5:5 --out " + tmp("never.safetensors"), &text), 0);
  EXPECT_NE(text.find("is empty"), std::string::npos) << text;
  EXPECT_FALSE(exists(tmp("never.json")));
}


// Issue #16 ------------------------------------------------------------------------------------------

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}
std::string uniq(const std::string& n) { return tmp(std::to_string(::getpid()) + "_" + n); }

// A small cart-pole dataset, made once per test process.
const std::string& small_dataset() {
  static const std::string p = [] {
    const std::string d = uniq("flags_data.safetensors");
    for (const std::string& f : {d, d + ".partial", d + ".partial.json"}) std::remove(f.c_str());
    EXPECT_EQ(run("datagen --task cartpole --episodes 2 --steps 4 --out " + d), 0);
    return d;
  }();
  return p;
}

// Every flag out of its range, or a -1 that used to mean "the default", exits 2 naming the flag. The
// commands are bounded with `timeout` only so that a regression fails instead of hanging (datagen's
// wrapped seed range ran forever).
TEST(Cli, FlagsOutOfRangeExitTwoNamingTheFlag) {
  const std::string data = small_dataset(), probs = uniq("flags_p.json");
  write(probs, R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [1, 0, 0, 0]}]})");
  const std::string train = "train --task cartpole --data " + data + " --out " + uniq("flags_m.safetensors") +
                            " --epochs 1 --layers 1 --width 8 --quiet";
  const std::string solve = "solve --task cartpole --problems " + probs + " --out " + uniq("flags_o.json");
  const std::string datagen = "datagen --task cartpole --out " + uniq("flags_d.safetensors");
  const std::string eval = "eval --task cartpole --methods warm-start --K 2 --episodes 1 --steps 2";
  struct Case { std::string args, flag; };
  const std::vector<Case> cases = {
      {train + " --val-every 0", "--val-every"},  // was SIGFPE
      {train + " --lr -1", "--lr"},
      {train + " --lr nan", "--lr"},
      {train + " --clip -1", "--clip"},
      {train + " --stop-after-epochs -1", "--stop-after-epochs"},
      {"train --task cartpole --data " + data + " --out " + uniq("flags_m.safetensors") + " --epochs 1 --width 8 --quiet --layers -1", "--layers"},
      {train + " --heads -1", "--heads"},
      {train + " --heads 3", "--heads"},  // 8 is not divisible by 3
      {"train --task cartpole --data " + data + " --out " + uniq("flags_m.safetensors") + " --epochs 1 --layers 1 --quiet --width 0", "--width"},
      {train + " --dropout 1.5", "--dropout"},
      {train + " --val-fraction 1", "--val-fraction"},
      {train + " --ensemble -2", "--ensemble"},
      {train + " --state-weight -1", "--state-weight"},
      {train + " --pd-weight nan", "--pd-weight"},
      {solve + " --iters -1", "--iters"},
      {solve + " --iters two", "--iters"},  // CLI11's own parse errors exit 2 too (105 and others before)
      {solve + " --no-such-flag 1", "--no-such-flag"},
      {solve + " --linesearch -1", "--linesearch"},
      {solve + " --samples -1 --optimizer mppi", "--samples"},
      {solve + " --lambda -1 --optimizer mppi", "--lambda"},
      {solve + " --budget-ms -1", "--budget-ms"},
      {datagen + " --seed-range 18446744073709551614:18446744073709551615", "--seed-range"},  // ran forever
      {datagen + " --seed-range 0:-1", "--seed-range"},  // -1 read as 2^64 - 1
      {datagen + " --seed-range -1:3", "--seed-range"},
      {datagen + " --episodes 1 --steps -5", "--steps"},
      {datagen + " --episodes 1 --chunk 0", "--chunk"},
      {eval + " --violation-beta -1", "--violation-beta"},
      {"eval --task cartpole --methods warm-start --episodes 1 --steps 2 --K 0", "--K"},
      {"eval --task cartpole --methods warm-start --K 2 --steps 2 --episodes 0", "--episodes"},
      {eval + " --episode-block -1", "--episode-block"},
      {"rollout --task cartpole --episodes 1 --steps -1", "--steps"},
      {"rollout --task cartpole --episodes 0", "--episodes"},
  };
  for (const Case& c : cases) {
    std::string out;
    const int rc = sh("timeout 120 " + std::string(MISO_BIN) + " " + c.args, &out);
    EXPECT_EQ(rc, 2) << c.args << "\n" << out;
    EXPECT_NE(out.find(c.flag), std::string::npos) << c.args << ": the message does not name " << c.flag << ":\n" << out;
  }
}


// A failing command leaves an existing output file byte for byte as it was.
TEST(Cli, AFailingCommandLeavesAnExistingOutputUntouched) {
  const std::string data = small_dataset(), out = uniq("keep.out"), probs = uniq("keep_p.json");
  const std::string before = "the previous run's output\n";
  write(probs, R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [1, 0, 0, 0]}]})");
  const std::string bad_probs = uniq("keep_bad.json");
  write(bad_probs, R"({"task": "cartpole", "problems": [{"state": [0, 0, 0], "goal": [1, 0, 0, 0]}]})");
  const std::string model = std::string(MISO_SOURCE_DIR) + "/python_free_tools/models/cartpole/miso-wta-K4.safetensors";
  const std::string ckpt_dir = uniq("a_folder");
  ::mkdir(ckpt_dir.c_str(), 0755);
  const std::vector<std::string> failing = {
      // The checkpoint cannot be written: its folder is missing, or its path is a folder (the first
      // validation's checkpoint fails after an epoch of training).
      "train --task cartpole --data " + data + " --out " + out + " --epochs 2 --layers 1 --width 8 --quiet --checkpoint " +
          uniq("no/such/dir/ck.safetensors"),
      "train --task cartpole --data " + data + " --out " + out + " --epochs 2 --layers 1 --width 8 --quiet --checkpoint " + ckpt_dir,
      "train --task cartpole --data " + data + " --out " + out + " --epochs 2 --val-every 0",
      "datagen --task cartpole --episodes 1 --steps 2 --chunk 0 --out " + out,
      "solve --task cartpole --problems " + bad_probs + " --out " + out,
      "predict --model " + data + " --problems " + probs + " --out " + out,
      "predict --model " + model + " --problems " + bad_probs + " --out " + out,
      "eval --task cartpole --methods warm-start,no-such-method --K 2 --episodes 1 --steps 2 --json " + out,
  };
  for (const std::string& args : failing) {
    write(out, before);
    std::string text;
    EXPECT_EQ(run(args, &text), 2) << args << "\n" << text;
    EXPECT_EQ(slurp(out), before) << args << ": the existing output changed";
  }
}

// `predict` never exits 0 with a non-finite candidate: a broken model is refused when it loads, a
// problem outside float32 when it is read, and a candidate that still is not finite fails the
// command naming the problem and the model.
TEST(Cli, PredictNeverExitsZeroWithANonFiniteCandidate) {
  const std::string bundled = std::string(MISO_SOURCE_DIR) + "/python_free_tools/models/cartpole/miso-wta-K4.safetensors";
  const std::string probs = uniq("pred_p.json"), out = uniq("pred_out.json");
  write(probs, R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [1, 0, 0, 0]}]})");
  ASSERT_EQ(run("predict --model " + bundled + " --problems " + probs + " --out " + out), 0);

  auto edited = [&](const std::string& name, const std::function<void(miso::io::SafeTensors&)>& edit) {
    miso::io::SafeTensors st = miso::io::read_safetensors(bundled);
    edit(st);
    const std::string p = uniq(name + ".safetensors");
    miso::io::write_safetensors(p, st);
    return p;
  };
  const std::string nan_model = edited("nan_weight", [](miso::io::SafeTensors& st) {
    const float nan = std::nanf("");
    std::memcpy(st.tensors[3].bytes.data(), &nan, 4);
  });
  const std::string zero_scale = edited("zero_scale", [](miso::io::SafeTensors& st) {
    auto j = nlohmann::json::parse(st.metadata.at("miso"));
    j["scalers"]["input_trajectory"]["scale"] = {0.0};
    st.metadata["miso"] = j.dump();
  });
  const std::string short_scaler = edited("short_scaler", [](miso::io::SafeTensors& st) {
    auto j = nlohmann::json::parse(st.metadata.at("miso"));
    j["scalers"]["reference"] = {{"mean", {0.0}}, {"scale", {1.0}}};  // cart-pole has 4 states
    st.metadata["miso"] = j.dump();
  });
  for (const std::string& m : {nan_model, zero_scale, short_scaler}) {
    std::remove(out.c_str());
    std::string text;
    EXPECT_EQ(run("predict --model " + m + " --problems " + probs + " --out " + out, &text), 2) << m << "\n" << text;
    EXPECT_NE(text.find(m), std::string::npos) << "the error does not name the model:\n" << text;
    EXPECT_FALSE(exists(out)) << m;
  }
  // 1e308 is no float32; 3e38 is one, but nothing the network can turn into a finite candidate.
  for (const char* goal : {"1e308", "-1e308", "3e38"}) {
    write(probs, std::string(R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [0, 0, 0, 0]}, {"state": [0, 0, 0, 0], "goal": [)") +
                     goal + R"(, 0, 0, 0]}]})");
    std::remove(out.c_str());
    std::string text;
    const int rc = run("predict --model " + bundled + " --problems " + probs + " --out " + out, &text);
    if (rc == 0) {  // acceptable only when every candidate is a number
      const auto doc = nlohmann::json::parse(slurp(out));
      for (const auto& p : doc["problems"])
        for (const auto& k : p["candidates"])
          for (const auto& row : k)
            for (const auto& v : row) EXPECT_TRUE(v.is_number()) << goal << ": predict exited 0 with a non-finite candidate";
    } else {
      EXPECT_EQ(rc, 2) << text;
      EXPECT_NE(text.find("problems[1]"), std::string::npos) << goal << ": the error does not name the problem:\n" << text;
      EXPECT_FALSE(exists(out));
    }
  }
}

}  // namespace
