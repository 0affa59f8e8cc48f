// miso_fuzz_replay TARGET [--accept] PATH... [--any PATH...]: feeds every file (directories: every file
// below them, in name order) to the fuzz target's entry function, as the libFuzzer binary would, in an
// ordinary build (ctest fuzz_replay_<target>: --accept tests/fuzz/corpus/<target> --any
// tests/fuzz/regressions/<target>). A find aborts, as under libFuzzer; the file being run is printed
// first, so the log names it. Files after --accept must also be accepted (the seeds stay valid files
// of the current formats: a refused one fails, to be regenerated with make_corpus.sh); after --any
// (the default), a refusal is fine.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "entries.hpp"
#include "miso/error.hpp"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: miso_fuzz_replay TARGET [--accept] PATH... [--any PATH...]  (targets:");
    for (const auto& t : miso::fuzz::targets()) std::fprintf(stderr, " %s", t.name);
    std::fprintf(stderr, ")\n");
    return 2;
  }
  try {
    const miso::fuzz::Target& target = miso::fuzz::find_target(argv[1]);
    std::vector<std::pair<fs::path, bool>> files;  // (file, must be accepted)
    bool must_accept = false;
    for (int i = 2; i < argc; ++i) {
      const fs::path p = argv[i];
      if (p == "--accept" || p == "--any") {
        must_accept = p == "--accept";
      } else if (fs::is_directory(p)) {
        for (const auto& e : fs::recursive_directory_iterator(p))
          if (e.is_regular_file() && e.path().filename() != "README.md") files.emplace_back(e.path(), must_accept);
      } else if (fs::exists(p)) {
        files.emplace_back(p, must_accept);
      } else {
        std::fprintf(stderr, "miso_fuzz_replay: '%s' does not exist\n", argv[i]);
        return 2;
      }
    }
    std::sort(files.begin(), files.end());
    int accepted = 0, wrongly_refused = 0;
    for (const auto& [f, must] : files) {
      std::ifstream in(f, std::ios::binary);
      const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      std::printf("%s: %s (%zu bytes): ", target.name, f.string().c_str(), bytes.size());
      std::fflush(stdout);
      const std::string refused = miso::fuzz::run_one(target, bytes.data(), bytes.size());
      std::printf("%s%s\n", refused.empty() ? "accepted" : "refused: ", refused.substr(0, 200).c_str());
      accepted += refused.empty();
      if (must && !refused.empty()) {
        std::printf("  ^ a seed must be accepted: regenerate the corpus (tests/fuzz/make_corpus.sh) if its format changed\n");
        ++wrongly_refused;
      }
    }
    std::printf("%s: %zu inputs replayed (%d accepted), no find\n", target.name, files.size(), accepted);
    if (wrongly_refused > 0) {
      std::printf("%s: %d seed(s) refused\n", target.name, wrongly_refused);
      return 1;
    }
  } catch (const miso::Error& e) {
    std::fprintf(stderr, "miso_fuzz_replay: %s\n", e.what());
    return 2;
  }
  return 0;
}
