// `miso toy`: the paper's illustrative example (reference.md §10) end to end: trains the ensemble,
// pairwise, winner-takes-all and mix variants and prints each output's final state beside the optima.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command_registry.hpp"
#include "host/io/dataset.hpp"
#include "host/io/safetensors.hpp"
#include "host/nn/toy.hpp"
#include "miso/error.hpp"

namespace {

struct ToyFlags {
  std::vector<uint64_t> seeds{0};
  int epochs = 5000;
  std::string json_out, data_out;
};

std::function<int()> setup_toy(CLI::App& sub);

MISO_COMMAND("toy",
             "The illustrative 1-D example: trains the four variants (ensemble, pd, wta, mix) on the two optimal "
             "sequences and prints each output's final state x_H next to the optima -1.5 and 2. --json OUT.json writes "
             "{\"variants\": {name: [x_H of each output]}, \"optima\": [-1.5, 2]} (first seed; all seeds under \"seeds\").",
             setup_toy);

std::function<int()> setup_toy(CLI::App& sub) {
               auto f = std::make_shared<ToyFlags>();
               sub.add_option("--seeds", f->seeds, "seeds to train (each variant, each seed)")->capture_default_str()->delimiter(',');
               sub.add_option("--epochs", f->epochs, "epochs (full batch of 2)")->capture_default_str();
               sub.add_option("--json", f->json_out, "write the final states as JSON");
               sub.add_option("--data-out", f->data_out, "also write the 2-instance toy dataset (for `miso train --task toy`)");
               return [f]() {
                 using namespace miso::nn;
                 MISO_CHECK(!f->seeds.empty(), "--seeds: give at least one seed");
                 MISO_CHECK(f->epochs >= 1, "--epochs must be >= 1 (got ", f->epochs, ")");
                 if (!f->data_out.empty()) miso::io::save_dataset(f->data_out, toy_dataset());
                 nlohmann::json variants = nlohmann::json::object(), per_seed = nlohmann::json::object();
                 std::printf("%-9s %5s  %-22s  %s\n", "variant", "seed", "final states x_H", "optima: -1.5, 2");
                 for (const auto& v : toy_variants()) {
                   for (size_t i = 0; i < f->seeds.size(); ++i) {
                     const ToyRun r = train_toy(v, f->seeds[i], f->epochs);
                     std::ostringstream xs;
                     for (size_t k = 0; k < r.final_states.size(); ++k) {
                       char buf[32];
                       std::snprintf(buf, sizeof buf, "%s%+.3f", k ? ", " : "", r.final_states[k]);
                       xs << buf;
                     }
                     std::printf("%-9s %5llu  %-22s\n", v.c_str(), static_cast<unsigned long long>(r.seed), xs.str().c_str());
                     if (i == 0) variants[v] = r.final_states;
                     per_seed[v][std::to_string(f->seeds[i])] = r.final_states;
                   }
                 }
                 if (!f->json_out.empty()) {
                   nlohmann::json doc = {{"variants", variants}, {"optima", {-1.5, 2.0}}, {"seeds", per_seed},
                                         {"epochs", f->epochs}};
                   const std::string s = doc.dump(1) + "\n";
                   miso::io::write_file_atomic(f->json_out, std::vector<uint8_t>(s.begin(), s.end()));
                 }
                 return 0;
               };
}

}  // namespace
