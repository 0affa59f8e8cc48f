// `miso sample-problems`: valid problem files for `miso solve`, reproducible from a seed.
#include <iostream>

#include "command_registry.hpp"
#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/sampling.hpp"

namespace {

struct SampleFlags {
  std::string task, out;
  int count = 16;
  unsigned long long seed = 0;
};

MISO_COMMAND("sample-problems", "Write N sampled problems of a task as a `miso solve` input file (problem i has seed S+i).",
             [](CLI::App& sub) {
               auto f = std::make_shared<SampleFlags>();
               sub.add_option("--task", f->task, ::miso::tools::task_option_help())->required();
               sub.add_option("--count", f->count, "number of problems")->capture_default_str();
               sub.add_option("--seed", f->seed, "seed of the first problem")->capture_default_str();
               sub.add_option("--out", f->out, "output JSON")->required();
               return [f]() {
                 MISO_CHECK(f->count >= 1, "--count must be >= 1 (got ", f->count, ")");
                 const auto pb = miso::sample_problems<double>(f->task, f->count, f->seed);
                 miso::write_json_file(f->out, miso::problems_to_json(pb));
                 std::cout << "wrote " << f->count << " " << f->task << " problems to " << f->out << "\n";
                 return 0;
               };
             });

}  // namespace
