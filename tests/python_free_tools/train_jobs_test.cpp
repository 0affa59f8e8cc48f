// `miso train-jobs` as a user runs it across sessions: jobs stopped by --time-limit-min (exit 3) and
// rerun continue from their checkpoints to the very bytes of an uninterrupted run; complete jobs are
// skipped; a bad job file exits 2 naming the line before anything trains; `train --time-limit-min`
// leaves --out unwritten until training completes.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {

std::string dir() {
  static const std::string d = ::testing::TempDir() + "/train_jobs_" + std::to_string(::getpid());
  static const int made = std::system(("mkdir -p " + d).c_str());
  (void)made;
  return d;
}
std::string tmp(const std::string& n) { return dir() + "/" + n; }

int run(const std::string& args, std::string* out = nullptr) {
  static int calls = 0;
  const std::string log = tmp("log_" + std::to_string(calls++) + ".txt");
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
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}

// Two small cart-pole jobs and an ensemble, with their outputs under `sub`/.
std::string jobs(const std::string& data, const std::string& sub) {
  const std::string net = " --layers 1 --width 8 --heads 2 --batch 16 --epochs 20 --val-every 3 --quiet";
  return "# a comment line\n"
         "--task cartpole --data " + data + " --out " + tmp(sub + "/wta.safetensors") + " --K 4 --loss wta" + net + "\n\n" +
         "--task cartpole --data " + data + " --out " + tmp(sub + "/reg.safetensors") + " --K 1" + net + "  # trailing comment\n" +
         "--task cartpole --data " + data + " --out " + tmp(sub + "/ens.safetensors") + " --ensemble 3" + net + "\n";
}

TEST(TrainJobs, StoppedAndRerunEqualsUninterrupted) {
  const std::string data = tmp("cartpole.safetensors");
  ASSERT_EQ(run("datagen --task cartpole --episodes 20 --out " + data), 0);
  std::ofstream(tmp("full.txt")) << jobs(data, "full");
  std::ofstream(tmp("part.txt")) << jobs(data, "part");
  ASSERT_EQ(run("train-jobs --jobs " + tmp("full.txt") + " --parallel 2 --log-dir " + tmp("logs_full")), 0);

  // 0.12 s, far less than 20 epochs of any job: each job stops with a checkpoint and no --out (or, on
  // a machine too loaded to start its thread in time, does not start).
  std::string out;
  ASSERT_EQ(run("train-jobs --jobs " + tmp("part.txt") + " --parallel 3 --time-limit-min 0.002 --log-dir " + tmp("logs_part") +
                    " --summary " + tmp("summary.json"),
                &out),
            3)
      << out;
  int stopped = 0;
  for (const char* m : {"wta", "reg", "ens"}) {
    EXPECT_FALSE(exists(tmp(std::string("part/") + m + ".safetensors"))) << m;
    stopped += exists(tmp(std::string("part/") + m + ".ckpt.safetensors"));
  }
  ASSERT_GE(stopped, 1) << out;
  EXPECT_NE(slurp(tmp("summary.json")).find("\"stopped\""), std::string::npos);
  ASSERT_EQ(run("train-jobs --jobs " + tmp("part.txt") + " --parallel 2 --log-dir " + tmp("logs_part"), &out), 0) << out;
  for (const char* m : {"wta", "reg", "ens"}) {
    const std::string a = slurp(tmp(std::string("full/") + m + ".safetensors")), b = slurp(tmp(std::string("part/") + m + ".safetensors"));
    ASSERT_FALSE(a.empty()) << m;
    EXPECT_EQ(a, b) << m << ": the resumed model differs from the uninterrupted one";
    EXPECT_EQ(slurp(tmp(std::string("full/") + m + ".ckpt.safetensors")), slurp(tmp(std::string("part/") + m + ".ckpt.safetensors"))) << m;
  }
  const std::string logs = slurp(tmp("logs_part/cartpole_ens.log")) + slurp(tmp("logs_part/cartpole_wta.log")) + slurp(tmp("logs_part/cartpole_reg.log"));
  EXPECT_NE(logs.find("resuming from"), std::string::npos);
  // Complete jobs are skipped.
  ASSERT_EQ(run("train-jobs --jobs " + tmp("part.txt") + " --dry-run", &out), 0);
  EXPECT_NE(out.find("complete, skipped"), std::string::npos) << out;
  EXPECT_EQ(out.find("start:"), std::string::npos) << out;
}

TEST(TrainJobs, ABadJobFileExitsTwoNamingTheLineAndTrainsNothing) {
  const std::string data = tmp("bad_cartpole.safetensors");
  ASSERT_EQ(run("datagen --task cartpole --episodes 2 --out " + data), 0);
  const std::string good = "--task cartpole --data " + data + " --out " + tmp("bad/a.safetensors") + " --layers 1 --width 8 --epochs 1\n";
  struct Case { const char* what; std::string line, needle; };
  const Case cases[] = {
      {"unknown flag", "--task cartpole --data " + data + " --out " + tmp("bad/b.safetensors") + " --bogus 1", ":2:"},
      {"same --out twice", good, "another job's"},
      {"a --resume of its own", "--task cartpole --data " + data + " --out " + tmp("bad/c.safetensors") + " --resume x", "--resume"},
      {"--val-every 0", "--task cartpole --data " + data + " --out " + tmp("bad/d.safetensors") + " --val-every 0", "--val-every"},
      {"--lr -1", "--task cartpole --data " + data + " --out " + tmp("bad/e.safetensors") + " --lr -1", "--lr"},
  };
  for (const Case& c : cases) {
    std::ofstream(tmp("bad.txt")) << good << c.line << "\n";
    std::string out;
    EXPECT_EQ(run("train-jobs --jobs " + tmp("bad.txt") + " --log-dir " + tmp("logs_bad"), &out), 2) << c.what;
    EXPECT_NE(out.find(c.needle), std::string::npos) << c.what << ": " << out;
    EXPECT_FALSE(exists(tmp("bad/a.safetensors"))) << c.what << ": a job ran although the file is invalid";
  }
  EXPECT_EQ(run("train-jobs --jobs " + tmp("no-such-file.txt")), 2);
}

TEST(Train, TimeLimitWritesACheckpointNotTheModel) {
  const std::string data = tmp("tl_cartpole.safetensors"), out_file = tmp("tl/m.safetensors");
  ASSERT_EQ(run("datagen --task cartpole --episodes 2 --out " + data), 0);
  ASSERT_EQ(std::system(("mkdir -p " + tmp("tl")).c_str()), 0);
  const std::string common = "train --task cartpole --data " + data + " --out " + out_file + " --layers 1 --width 8 --epochs 4 --quiet";
  std::string out;
  ASSERT_EQ(run(common + " --time-limit-min 0.00001", &out), 3) << out;
  EXPECT_FALSE(exists(out_file));
  EXPECT_TRUE(exists(tmp("tl/m.ckpt.safetensors")));
  EXPECT_NE(out.find("--resume"), std::string::npos) << out;
  ASSERT_EQ(run(common + " --resume " + tmp("tl/m.ckpt.safetensors")), 0);
  EXPECT_TRUE(exists(out_file));
}

}  // namespace
