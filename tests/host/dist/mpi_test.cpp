// Run by ctest as `mpirun -np 2 dist_mpi_test`: the communicator's collectives on real MPI ranks, a
// failure on one rank reported on all, and data-parallel training on 2 ranks against one process
// (rank 0 also trains alone): the summed gradient equals the whole batch's to float summation
// order, parameters after a few epochs stay within a bound, and both ranks hold the same bits.
// Collectives are never skipped by an early ASSERT, so a failure on one rank cannot hang the other.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "host/dist/allreduce.hpp"
#include "host/io/dataset.hpp"
#include "miso/tasks.hpp"

namespace miso::dist {
namespace {

const Communicator& world() { return Communicator::world(); }

TEST(Mpi, RunsOnSeveralRanks) {
  EXPECT_TRUE(world().uses_mpi());
  EXPECT_GE(world().size(), 2) << "run under mpirun -np 2 (or more)";
}

TEST(Mpi, SumGatherBroadcast) {
  const int r = world().rank(), R = world().size();
  std::vector<float> f{1.f + r, 0.5f * r};
  std::vector<double> d{1e300 / R, static_cast<double>(r)};
  world().sum(f.data(), 2);
  world().sum(d.data(), 2);
  EXPECT_EQ(f[0], R + R * (R - 1) / 2.f);
  EXPECT_EQ(d[1], R * (R - 1) / 2.0);
  EXPECT_DOUBLE_EQ(d[0], 1e300);
  const auto all = world().gather(std::string(static_cast<size_t>(r), 'a' + r));
  if (world().root()) {
    ASSERT_EQ(static_cast<int>(all.size()), R);
    for (int q = 0; q < R; ++q) EXPECT_EQ(all[q], std::string(static_cast<size_t>(q), 'a' + q));
  } else {
    EXPECT_TRUE(all.empty());
  }
  EXPECT_EQ(world().broadcast(world().root() ? "from rank 0" : "ignored"), "from rank 0");
}

TEST(Mpi, AFailureOnOneRankIsAnErrorOnEveryRankNamingIt) {
  const int last = world().size() - 1;
  std::string what;
  try {
    run_checked(world(), [&] {
      if (world().rank() == last) throw Error("disk full");
    });
  } catch (const CollectiveError& e) {
    what = e.what();
  }
  EXPECT_NE(what.find("rank " + std::to_string(last) + " of " + std::to_string(world().size()) + ": disk full"), std::string::npos)
      << what;
  EXPECT_NO_THROW(world().check(""));
}

// A deterministic synthetic cart-pole dataset (finite values, the same on every rank).
io::Dataset synthetic(int64_t n) {
  io::Dataset d = io::make_dataset("cartpole", n);
  std::uint64_t s = 12345;
  auto next = [&s] {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<float>(static_cast<double>(s >> 11) / 9007199254740992.0 * 2 - 1);
  };
  for (auto* v : {&d.current_state, &d.reference, &d.input_trajectory, &d.state_trajectory, &d.warm_start_input_trajectory,
                  &d.warm_start_state_trajectory})
    for (float& x : *v) x = next();
  return d;
}

nn::TrainOptions train_options(nn::LossKind loss) {
  nn::TrainOptions o;
  o.task = "cartpole";
  o.config = nn::default_config("cartpole", 4);
  o.config.n_layer = 1;
  o.config.n_embd = 16;
  o.config.n_head = 2;
  o.config.dropout = 0.1;  // masks of a slice must be the whole batch's
  o.loss = loss;
  o.weights = nn::default_loss_weights("cartpole", loss);
  o.epochs = 3;
  o.batch = 11;            // 40 training instances: batches of 11, 11, 11, 7, split unevenly over the ranks
  o.val_every = 1;
  o.seed = 3;
  return o;
}

double norm(const std::vector<float>& a) {
  double s = 0;
  for (float x : a) s += double(x) * x;
  return std::sqrt(s);
}
double diff_norm(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  return std::sqrt(s);
}

class DataParallelTraining : public ::testing::TestWithParam<nn::LossKind> {};

TEST_P(DataParallelTraining, EqualsOneRankUpToFloatSummationOrder) {
  const io::Dataset data = synthetic(50);
  const nn::TrainOptions base = train_options(GetParam());

  // 2+ ranks: record the first batch's local (before the sum) and summed gradients.
  auto mpi = make_mpi_allreduce(world());
  nn::TrainOptions par = base;
  par.data_parallel = data_parallel(world(), *mpi);
  std::vector<float> local_first, summed_first;
  par.data_parallel.sum_gradients = [&](float* g, int64_t n) {
    const bool first = summed_first.empty();
    if (first) local_first.assign(g, g + n);
    mpi->sum(g, n);
    if (first) summed_first.assign(g, g + n);
  };
  const nn::TrainResult rp = nn::train_model(data, par);
  const std::vector<float>& theta_par = rp.last.members[0];

  // Every rank holds the same parameters, bit for bit.
  const std::string mine(reinterpret_cast<const char*>(theta_par.data()), theta_par.size() * sizeof(float));
  const auto all = world().gather(mine);
  for (size_t r = 1; r < all.size(); ++r) EXPECT_TRUE(all[r] == all[0]) << "rank " << r << " diverged from rank 0";

  if (!world().root()) return;
  // One process over the whole batches, its first gradient recorded the same way.
  nn::TrainOptions one = base;
  std::vector<float> whole_first;
  one.data_parallel.sum_gradients = [&](float* g, int64_t n) {
    if (whole_first.empty()) whole_first.assign(g, g + n);
  };
  const nn::TrainResult r1 = nn::train_model(data, one);
  const std::vector<float>& theta_one = r1.last.members[0];
  const std::vector<float> theta0 = nn::make_model(base.task, base.config, base.kind, 1, base.seed).members[0];
  ASSERT_EQ(summed_first.size(), whole_first.size());

  // The summed gradient is the whole batch's (float summation order apart); a rank's own slice is not.
  const double g = norm(whole_first);
  ASSERT_GT(g, 0);
  EXPECT_LT(diff_norm(summed_first, whole_first) / g, 1e-5);
  EXPECT_GT(diff_norm(local_first, whole_first) / g, 1e-2);
  // After 3 epochs (12 AdamW steps) the parameters stay on one rank's path: the gap between the
  // runs is a small fraction of how far training moved them.
  const double moved = diff_norm(theta_one, theta0), gap = diff_norm(theta_par, theta_one);
  EXPECT_GT(moved, 0);
  EXPECT_LT(gap / moved, 1e-4) << "gap " << gap << ", moved " << moved;
  std::printf("[ data ] loss %s: first gradient rel. diff %.3g (a slice alone: %.3g), params gap/moved %.3g after %d epochs\n",
              nn::loss_kind_name(base.loss), diff_norm(summed_first, whole_first) / g, diff_norm(local_first, whole_first) / g,
              gap / moved, base.epochs);
  // The epoch losses are summed over the ranks too.
  ASSERT_EQ(rp.history.size(), r1.history.size());
  for (size_t e = 0; e < rp.history.size(); ++e)
    EXPECT_NEAR(rp.history[e].train_loss, r1.history[e].train_loss, 1e-4 * std::abs(r1.history[e].train_loss)) << "epoch " << e + 1;
}

INSTANTIATE_TEST_SUITE_P(Losses, DataParallelTraining, ::testing::Values(nn::LossKind::None, nn::LossKind::Wta, nn::LossKind::Mix),
                         [](const auto& info) { return std::string(nn::loss_kind_name(info.param)); });

}  // namespace
}  // namespace miso::dist

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  miso::dist::Communicator::world();  // MPI_Init before any test; every rank reports (mpirun fails if one does)
  return RUN_ALL_TESTS();
}
