// The fuzz targets' entry functions (tests/fuzz/README.md). Each takes one input's bytes and feeds
// them to a loader exactly as the tools do; it returns normally when the loader accepts the input or
// refuses it with miso::Error. Anything else is a find: a sanitizer report, a crash, a hang, an
// allocation past libFuzzer's limit, an exception of another type (the loaders promise miso::Error
// naming the file), or a broken property checked after an accepted load (a round trip that does not
// give the same thing back). The libFuzzer binaries (fuzz_<target>, MISO_FUZZ=ON) and the replay
// driver of the ordinary build (miso_fuzz_replay, ctest fuzz_replay_<target>) call the same functions.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "host/io/dataset.hpp"
#include "host/nn/trainer.hpp"

namespace miso::fuzz {

using EntryFn = void (*)(const uint8_t* data, size_t size);

struct Target {
  const char* name;
  EntryFn run;
  const char* what;
};

//! safetensors, model, dataset, checkpoint, problems.
const std::vector<Target>& targets();
//! The target of that name; throws miso::Error for an unknown one.
const Target& find_target(const std::string& name);

//! One input through a target, under the find policy above: miso::Error is a refusal (its message is
//! returned; "" when the input was accepted), any other exception prints its type and message and aborts.
std::string run_one(const Target& t, const uint8_t* data, size_t size);

// The checkpoint target resumes training (nn::train_model with TrainOptions::resume, zero further
// epochs) from the input, so the input is a checkpoint of a fixed run: a small dataset and the
// options below. The first byte of an input picks the run (bit 0: 0 a K = 2 Transformer, WTA loss;
// 1 an ensemble of two K = 1 members); the checkpoint file follows it. tests/fuzz/make_seeds.cpp
// writes checkpoints of both runs as seeds.
constexpr int kCheckpointRuns = 2;
//! The dataset every checkpoint input is resumed with (cart-pole, 12 instances, fixed values).
const io::Dataset& checkpoint_dataset();
//! The options of run r (epochs 2, checkpointing off; the target sets resume).
nn::TrainOptions checkpoint_options(int run);

}  // namespace miso::fuzz
