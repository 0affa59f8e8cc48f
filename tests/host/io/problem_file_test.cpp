// Problem JSON parsing: valid documents round-trip, every malformed field is named in the error.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/sampling.hpp"

namespace miso {
namespace {

using nlohmann::json;

json cartpole_doc() {
  return json::parse(R"({"task": "cartpole", "problems": [
    {"state": [0.1, 0, 0.2, 0], "goal": [1, 0, 0, 0], "candidates": [[0,0,0,0,0,0,0,0,0], [[1],[1],[1],[1],[1],[1],[1],[1],[1]]]},
    {"state": [0.3, 0, -0.2, 0], "goal": [-1, 0, 0, 0], "id": 17, "candidates": [[0,0,0,0,0,0,0,0,0], [2,2,2,2,2,2,2,2,2]]}]})");
}

void expect_error(const json& doc, const std::string& needle) {
  try {
    parse_problem_file(doc, "in.json");
    ADD_FAILURE() << "no error, expected: " << needle;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "got: " << e.what();
  }
}

TEST(ProblemFile, ParsesGoalsCandidatesAndIds) {
  const ProblemFile f = parse_problem_file(cartpole_doc(), "in.json");
  EXPECT_EQ(f.problems.B, 2);
  EXPECT_EQ(f.K, 2);
  EXPECT_TRUE(f.candidates_given);
  EXPECT_EQ(f.problems.ids[0], 0u);
  EXPECT_EQ(f.problems.ids[1], 17u);
  EXPECT_DOUBLE_EQ(f.problems.reference[9 * 4], 1.0);  // goal broadcast to the last row
  EXPECT_DOUBLE_EQ(f.candidates[9 + 3], 1.0);          // problem 0, candidate 1, t = 3
  EXPECT_DOUBLE_EQ(f.candidates[(2 + 1) * 9], 2.0);    // problem 1, candidate 1, t = 0
}

TEST(ProblemFile, NoCandidatesMeansOneZeroSequence) {
  const auto pb = sample_problems<double>("driving", 2, 1);
  const ProblemFile f = parse_problem_file(problems_to_json(pb), "in.json");
  EXPECT_EQ(f.K, 1);
  EXPECT_FALSE(f.candidates_given);
  EXPECT_EQ(f.candidates.size(), 2u * 40 * 2);
  EXPECT_EQ(f.problems.reference, pb.reference);  // the written file reads back exactly
  EXPECT_EQ(f.problems.x0, pb.x0);
}

TEST(ProblemFile, EveryBadFieldIsNamed) {
  json d = cartpole_doc();
  d["task"] = "boat";
  expect_error(d, "unknown task 'boat'");
  d = cartpole_doc();
  d.erase("problems");
  expect_error(d, "\"problems\" (an array) is missing");
  d = cartpole_doc();
  d["problems"][1]["state"] = {1, 2, 3};
  expect_error(d, "problems[1].state has 3 entries, expected 4");
  d = cartpole_doc();
  d["problems"][0]["state"][2] = "x";
  expect_error(d, "problems[0].state[2] must be a number");
  d = cartpole_doc();
  d["problems"][0]["state"][2] = nullptr;  // how NaN usually arrives in JSON
  expect_error(d, "problems[0].state[2] must be a number");
  d = cartpole_doc();
  d["problems"][1]["candidates"].push_back(d["problems"][1]["candidates"][0]);
  expect_error(d, "problems[1].candidates has 3 sequences but problems[0] has 2");
  d = cartpole_doc();
  d["problems"][0]["candidates"][1].erase(0);
  expect_error(d, "problems[0].candidates[1] has 8 rows, expected 9");
  d = cartpole_doc();
  d["problems"][1].erase("goal");
  expect_error(d, "problems[1] needs \"goal\" for task cartpole");
  d = cartpole_doc();
  d["problems"][1]["reference"] = json::array();
  expect_error(d, "has both \"goal\" and \"reference\"");
  d = cartpole_doc();
  d["problems"][1].erase("candidates");
  expect_error(d, "give candidates for every problem or for none");
  d = cartpole_doc();
  d["problems"][0]["id"] = -3;
  expect_error(d, "problems[0].id must be a non-negative integer");
  expect_error(json::parse("[1, 2]"), "must be a JSON object");
}

TEST(ProblemFile, OverflowingNumbersAreNotFinite) {
  json d = cartpole_doc();
  d["problems"][0]["goal"][0] = std::numeric_limits<double>::infinity();
  expect_error(d, "problems[0].goal[0] is not finite");
}

TEST(ProblemFile, MissingAndMalformedFiles) {
  EXPECT_THROW(read_problem_file("/nonexistent/in.json"), Error);
  const std::string path = ::testing::TempDir() + "/malformed.json";
  FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("{\"task\": \"toy\", \"problems\": [", f);
  std::fclose(f);
  try {
    read_problem_file(path);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("malformed JSON at byte"), std::string::npos) << e.what();
  }
}


// Issue #16: a problems file is read strictly.
std::string read_refusal(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  FILE* f = std::fopen(path.c_str(), "wb");
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
  try {
    read_problem_file(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ProblemFile, AKeyGivenTwiceIsRefused) {
  // nlohmann keeps the last: the state the user wrote first was dropped without a word.
  const std::string why = read_refusal(
      "dup.json", R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "state": [1, 0, 0, 0], "goal": [0, 0, 0, 0]}]})");
  EXPECT_NE(why.find("\"state\" appears twice"), std::string::npos) << why;
  EXPECT_NE(why.find("dup.json"), std::string::npos) << why;
}

TEST(ProblemFile, BytesAfterANulAreRefused) {
  std::string text = R"({"task": "cartpole", "problems": [{"state": [0, 0, 0, 0], "goal": [0, 0, 0, 0]}]})";
  text.push_back('\0');
  text += "this was ignored";
  const std::string why = read_refusal("nul.json", text);
  EXPECT_NE(why.find("NUL byte at byte"), std::string::npos) << why;
}

TEST(ProblemFile, AnIdBeyond32BitsIsRefusedNotTruncated) {
  json d = cartpole_doc();
  d["problems"][1]["id"] = 4294967296ull + 32;  // read as 32 before
  expect_error(d, "problems[1].id");
}

TEST(ProblemFile, NumbersOutsideFloat32AreRefused) {
  // The engine computes in float32: 1e308 became inf in `predict` and `solve`.
  json d = cartpole_doc();
  d["problems"][1]["state"][2] = -1e308;
  expect_error(d, "problems[1].state[2]");
  d = cartpole_doc();
  d["problems"][0]["goal"][0] = 1e39;
  expect_error(d, "float32");
}

}  // namespace
}  // namespace miso
