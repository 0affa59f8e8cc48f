// The `miso` binary as a user runs it: sample -> solve -> rollout -> datagen -> eval work and write
// their files; bad input exits non-zero with a message naming the field, and leaves no output file.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

namespace {

std::string tmp(const std::string& n) { return ::testing::TempDir() + "/cli_" + n; }

// Runs miso with args; returns the exit status and fills out with stdout+stderr.
int run(const std::string& args, std::string* out = nullptr) {
  static int calls = 0;  // ctest runs the tests of this file as parallel processes: one log per call
  const std::string log = tmp("log_" + std::to_string(::getpid()) + "_" + std::to_string(calls++) + ".txt");
  const int rc = std::system((std::string(MISO_BIN) + " " + args + " > " + log + " 2>&1").c_str());
  if (out) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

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
  EXPECT_NE(text.find("--iters must be >= 1"), std::string::npos) << text;
  EXPECT_NE(run("solve --task driving --problems " + tmp("ok.json") + " --out " + tmp("never.json"), &text), 0);
  EXPECT_NE(text.find("does not match the file's task"), std::string::npos) << text;
  EXPECT_NE(run("datagen --task cartpole --seed-range 5:5 --out " + tmp("never.safetensors"), &text), 0);
  EXPECT_NE(text.find("is empty"), std::string::npos) << text;
  EXPECT_FALSE(exists(tmp("never.json")));
}

}  // namespace
