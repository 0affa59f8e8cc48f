// Atomic writes (miso/atomic_file.hpp): the temp files that killed runs left beside an output
// (OUT.tmp.<pid>) are removed by the next write of that output, when their process is gone; a live
// writer's temp file, other files' temp files and names that are not a pid are left alone.
#include "miso/atomic_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

namespace miso {
namespace {

bool exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}
void touch(const std::string& p) { std::ofstream(p) << "a killed run's bytes"; }

// The pid of a process that has exited (and been reaped).
pid_t dead_pid() {
  const pid_t pid = ::fork();
  if (pid == 0) ::_exit(0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  return pid;
}

TEST(AtomicFile, TheNextWriteRemovesTheTempFilesOfDeadWritersOnly) {
  const std::string dir = ::testing::TempDir() + "/atomic_" + std::to_string(::getpid());
  ASSERT_EQ(::mkdir(dir.c_str(), 0755), 0);
  const std::string out = dir + "/model.safetensors";
  const std::string orphan = out + ".tmp." + std::to_string(dead_pid());
  const std::string live = out + ".tmp." + std::to_string(::getppid());  // our parent is alive
  const std::string other = dir + "/other.safetensors.tmp." + std::to_string(dead_pid());
  const std::string not_a_pid = out + ".tmp.12ab";
  for (const auto& p : {orphan, live, other, not_a_pid}) touch(p);
  write_file_atomic(out, "new bytes");
  EXPECT_EQ(read_file(out), "new bytes");
  EXPECT_FALSE(exists(orphan)) << "a dead writer's temp file was left behind";
  EXPECT_TRUE(exists(live)) << "a live writer's temp file was removed";
  EXPECT_TRUE(exists(other)) << "another output's temp file was removed";
  EXPECT_TRUE(exists(not_a_pid));
  EXPECT_FALSE(exists(out + ".tmp." + std::to_string(::getpid())));  // our own is renamed into place
  for (const auto& p : {live, other, not_a_pid, out}) std::remove(p.c_str());
  ::rmdir(dir.c_str());
}

}  // namespace
}  // namespace miso
