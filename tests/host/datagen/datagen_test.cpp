// Data generation: an interrupted-and-resumed run equals an uninterrupted one bit for bit, shards
// merge to the whole, and mismatched resumes or overlapping shards are refused.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>

#include "host/io/dataset.hpp"
#include "miso/datagen.hpp"
#include "miso/error.hpp"

namespace miso {
namespace {

// A fresh output path: leftovers of an earlier run (final, partial or sidecar file) are removed.
std::string tmp(const std::string& name) {
  const std::string p = ::testing::TempDir() + "/datagen_" + name + ".safetensors";
  for (const std::string& f : {p, p + ".partial", p + ".partial.json"}) std::remove(f.c_str());
  return p;
}

void expect_same(const io::Dataset& a, const io::Dataset& b) {
  ASSERT_EQ(a.n, b.n);
  EXPECT_EQ(a.current_state, b.current_state);
  EXPECT_EQ(a.reference, b.reference);
  EXPECT_EQ(a.input_trajectory, b.input_trajectory);
  EXPECT_EQ(a.state_trajectory, b.state_trajectory);
  EXPECT_EQ(a.warm_start_input_trajectory, b.warm_start_input_trajectory);
  EXPECT_EQ(a.warm_start_state_trajectory, b.warm_start_state_trajectory);
  EXPECT_EQ(a.episode, b.episode);
  EXPECT_EQ(a.step, b.step);
}

DatagenOptions small(const std::string& task, const std::string& out, std::uint64_t a, std::uint64_t b) {
  DatagenOptions o = default_datagen_options(task);
  o.seed_begin = a;
  o.seed_end = b;
  o.steps = 6;
  o.chunk_episodes = 2;
  o.out = out;
  o.progress = false;
  return o;
}

class Datagen : public ::testing::TestWithParam<std::string> {};

TEST_P(Datagen, ResumeAfterInterruptionEqualsOneRun) {
  const std::string task = GetParam();
  const auto whole = small(task, tmp(task + "_whole"), 0, 7);
  ASSERT_TRUE(run_datagen(whole));
  auto cut = small(task, tmp(task + "_cut"), 0, 7);
  cut.stop_after_chunks = 2;  // interrupted after 4 of 7 episodes
  ASSERT_FALSE(run_datagen(cut));
  EXPECT_THROW(io::load_dataset(cut.out), Error);  // nothing at the final path yet
  const io::Dataset partial = io::load_dataset(cut.out + ".partial");
  EXPECT_EQ(partial.n, 4 * 6);
  cut.stop_after_chunks = 0;
  ASSERT_TRUE(run_datagen(cut));
  const io::Dataset a = io::load_dataset(whole.out), b = io::load_dataset(cut.out);
  expect_same(a, b);
  EXPECT_EQ(a.n, 7 * 6);
  EXPECT_EQ(a.episode.front(), 0);
  EXPECT_EQ(a.episode.back(), 6);
  // The oracle relabels from the logged warm start: its cost is never above the online result's
  // own starting point, so the labels differ from the warm starts somewhere.
  EXPECT_NE(a.input_trajectory, a.warm_start_input_trajectory);
}

TEST_P(Datagen, ShardsMergeToTheWhole) {
  const std::string task = GetParam();
  const auto whole = small(task, tmp(task + "_w2"), 0, 5);
  const std::string s0 = tmp(task + "_s0"), s1 = tmp(task + "_s1"), merged = tmp(task + "_merged");
  ASSERT_TRUE(run_datagen(whole));
  ASSERT_TRUE(run_datagen(small(task, s1, 3, 5)));
  ASSERT_TRUE(run_datagen(small(task, s0, 0, 3)));
  merge_datasets({s1, s0}, merged);
  expect_same(io::load_dataset(whole.out), io::load_dataset(merged));
  EXPECT_THROW(merge_datasets({s0, whole.out}, tmp(task + "_bad")), Error);  // overlap
}

INSTANTIATE_TEST_SUITE_P(Tasks, Datagen, ::testing::Values("cartpole", "reacher", "driving"));

// An oracle that cannot move (MPPI without noise: every sample is the nominal) is counted on every
// instance and noted; the paper's oracle improves on most instances and is not.
TEST(DatagenOracleCheck, AStalledOracleIsCountedAndNoted) {
  DatagenOptions o = small("reacher", tmp("stalled"), 0, 2);
  o.oracle.mppi.noise_sigma = {0.0, 0.0};
  o.progress = true;
  DatagenReport r;
  ::testing::internal::CaptureStderr();
  ASSERT_TRUE(run_datagen(o, &r));
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(r.generated, 2 * o.steps);
  EXPECT_EQ(r.oracle_no_progress, r.generated);
  EXPECT_NE(err.find("the oracle did not lower the warm start's cost"), std::string::npos) << err;

  DatagenOptions p = small("reacher", tmp("oracle_ok"), 0, 2);
  p.progress = true;
  DatagenReport q;
  ::testing::internal::CaptureStderr();
  ASSERT_TRUE(run_datagen(p, &q));
  const std::string err2 = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(q.generated, 2 * p.steps);
  EXPECT_LT(2 * q.oracle_no_progress, q.generated);
  EXPECT_EQ(err2.find("did not lower"), std::string::npos) << err2;
}

TEST(DatagenErrors, ResumeWithOtherOptionsIsRefused) {
  auto o = small("cartpole", tmp("opts"), 0, 6);
  o.stop_after_chunks = 1;
  ASSERT_FALSE(run_datagen(o));
  auto other = o;
  other.oracle.boxddp.iterations = 4;
  try {
    run_datagen(other);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("was made with other options"), std::string::npos) << e.what();
  }
  EXPECT_THROW(run_datagen(small("cartpole", tmp("empty"), 5, 5)), Error);
  auto timed = small("cartpole", tmp("timed"), 0, 2);
  timed.online.wall_ms = 5;
  EXPECT_THROW(run_datagen(timed), Error);
}


// Issue #16: the checkpoint is one file that the rerun can always resume from.
bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

TEST(DatagenResume, KilledBetweenThePartialFileAndItsSidecarTheRerunResumes) {
  const auto whole = small("cartpole", tmp("pair_whole"), 0, 5);
  ASSERT_TRUE(run_datagen(whole));
  auto cut = small("cartpole", tmp("pair_cut"), 0, 5);
  cut.stop_after_chunks = 1;
  ASSERT_FALSE(run_datagen(cut));
  ASSERT_TRUE(exists(cut.out + ".partial"));
  std::remove((cut.out + ".partial.json").c_str());  // killed before the sidecar was written
  cut.stop_after_chunks = 0;
  ASSERT_TRUE(run_datagen(cut));  // refused before: "... exists without ....partial.json; delete both to start over"
  expect_same(io::load_dataset(whole.out), io::load_dataset(cut.out));
  EXPECT_FALSE(exists(cut.out + ".partial"));
  EXPECT_FALSE(exists(cut.out + ".partial.json"));
}

TEST(DatagenResume, ThePartialFileStillRefusesOtherOptionsWithoutItsSidecar) {
  auto o = small("cartpole", tmp("pair_opts"), 0, 6);
  o.stop_after_chunks = 1;
  ASSERT_FALSE(run_datagen(o));
  std::remove((o.out + ".partial.json").c_str());
  auto other = o;
  other.oracle.boxddp.iterations = 4;
  other.stop_after_chunks = 0;
  try {
    run_datagen(other);
    ADD_FAILURE() << "resumed a partial file made with other options";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("was made with other options"), std::string::npos) << e.what();
  }
}

TEST(DatagenResume, TempFilesOfAKilledRunAreRemovedByTheNextRun) {
  const auto o = small("cartpole", tmp("orphans"), 0, 2);  // one chunk: the rerun never writes the partial file
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);  // pid is now a dead process's
  const std::string orphans[] = {o.out + ".tmp." + std::to_string(pid), o.out + ".partial.tmp." + std::to_string(pid)};
  for (const auto& f : orphans) std::ofstream(f) << "a killed run's bytes";
  ASSERT_TRUE(run_datagen(o));
  for (const auto& f : orphans) EXPECT_FALSE(exists(f)) << f << " was left behind";
}

}  // namespace
}  // namespace miso
