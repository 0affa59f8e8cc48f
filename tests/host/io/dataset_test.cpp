// Dataset files: round trip, merging, and refusal of inconsistent files.
#include "host/io/dataset.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>

#include "common/bounded.hpp"
#include "host/io/safetensors.hpp"
#include "miso/error.hpp"

namespace miso::io {
namespace {

std::string tmp_path(const std::string& name) { return ::testing::TempDir() + "/ds_" + std::to_string(::getpid()) + "_" + name; }

Dataset sample(int64_t n, float base) {
  Dataset d = make_dataset("cartpole", n);
  for (size_t i = 0; i < d.reference.size(); ++i) d.reference[i] = base + 0.5f * static_cast<float>(i);
  for (size_t i = 0; i < d.input_trajectory.size(); ++i) d.input_trajectory[i] = base - static_cast<float>(i);
  for (size_t i = 0; i < d.current_state.size(); ++i) d.current_state[i] = base * 2 + static_cast<float>(i);
  for (int64_t i = 0; i < n; ++i) { d.episode.push_back(i / 2); d.step.push_back(i % 2); }
  return d;
}

TEST(Dataset, ShapesFollowTheTask) {
  const Dataset d = make_dataset("driving", 3);
  EXPECT_EQ(d.reference.size(), 3u * 41 * 5);
  EXPECT_EQ(d.input_trajectory.size(), 3u * 40 * 2);
  EXPECT_EQ(d.current_state.size(), 3u * 5);
  EXPECT_THROW(make_dataset("nosuchtask", 1), Error);
}

TEST(Dataset, RoundTripsAndMerges) {
  const Dataset a = sample(4, 1.f), b = sample(3, -2.f);
  const std::string p = tmp_path("a.safetensors");
  save_dataset(p, a);
  const Dataset back = load_dataset(p);
  EXPECT_EQ(back.task, "cartpole");
  EXPECT_EQ(back.n, 4);
  EXPECT_EQ(back.reference, a.reference);
  EXPECT_EQ(back.input_trajectory, a.input_trajectory);
  EXPECT_EQ(back.episode, a.episode);
  const Dataset ab = concatenate_datasets({a, b});
  EXPECT_EQ(ab.n, 7);
  EXPECT_EQ(ab.current_state.size(), 7u * 4);
  const Dataset sub = dataset_subset(ab, {4, 0});
  EXPECT_EQ(sub.n, 2);
  EXPECT_EQ(std::vector<float>(sub.current_state.begin(), sub.current_state.begin() + 4),
            std::vector<float>(b.current_state.begin(), b.current_state.begin() + 4));
  EXPECT_EQ(sub.episode, (std::vector<int64_t>{0, 0}));
  Dataset other = make_dataset("toy", 1);
  Dataset copy = a;
  EXPECT_THROW(append_dataset(copy, other), Error);
}

TEST(Dataset, RefusesInconsistentFiles) {
  Dataset a = sample(2, 0.f);
  a.reference.pop_back();
  EXPECT_THROW(save_dataset(tmp_path("bad.safetensors"), a), Error);
  Dataset nanset = sample(2, 0.f);
  nanset.input_trajectory[3] = std::nanf("");
  EXPECT_THROW(validate_dataset(nanset), Error);
  // A file whose field has the wrong shape, or lacks the format tag.
  SafeTensors st;
  const Dataset ok = sample(2, 0.f);
  st.metadata = {{"format", "miso-dataset"}, {"version", "1"}, {"task", "cartpole"}};
  st.add_f32("current_state", {2, 4}, ok.current_state.data());
  st.add_f32("reference", {2, 9, 4}, ok.reference.data());  // H+1 = 10 rows expected
  st.add_f32("input_trajectory", {2, 9, 1}, ok.input_trajectory.data());
  st.add_f32("state_trajectory", {2, 10, 4}, ok.state_trajectory.data());
  st.add_f32("warm_start_input_trajectory", {2, 9, 1}, ok.warm_start_input_trajectory.data());
  st.add_f32("warm_start_state_trajectory", {2, 10, 4}, ok.warm_start_state_trajectory.data());
  const std::string p = tmp_path("shape.safetensors");
  write_safetensors(p, st);
  try {
    load_dataset(p);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("reference"), std::string::npos) << e.what();
  }
  st.metadata.erase("format");
  write_safetensors(p, st);
  EXPECT_THROW(load_dataset(p), Error);
}


// Issue #16: the instance count comes from current_state's shape, which must be [N, nx] with its N x nx
// values present: [10^12, 0] holds no bytes, yet was taken as 10^12 instances and allocated.
TEST(Dataset, TheInstanceCountIsCheckedAgainstTheBytesPresentBeforeAllocating) {
  const Dataset ok = sample(2, 0.f);
  SafeTensors st;
  st.metadata = {{"format", "miso-dataset"}, {"version", "1"}, {"task", "cartpole"}};
  st.add_f32("current_state", {1000000000000, 0}, nullptr);
  st.add_f32("reference", {2, 10, 4}, ok.reference.data());
  const std::string p = tmp_path("huge_n.safetensors");
  write_safetensors(p, st);
  const std::string what = test::run_with_memory_cap([&] { load_dataset(p); });
  EXPECT_EQ(what.rfind("error: ", 0), 0u) << what;
  EXPECT_NE(what.find("current_state"), std::string::npos) << what;
  EXPECT_NE(what.find("[1000000000000, 0]"), std::string::npos) << what;
}

}  // namespace
}  // namespace miso::io
