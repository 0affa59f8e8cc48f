// The paper's illustrative example (reference.md §10) end to end: the 2-sample dataset of the two
// optimal sequences, the four variants (ensemble, pairwise, winner-takes-all, mix) trained as §10
// says, and each output's final state x_H. `miso toy` and tests/host/nn/toy_test.cpp use this.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "host/io/dataset.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {

//! The two optima as a dataset: to -1.5 with [-1, -0.5, 0, 0, 0], to 2 with [1, 1, 0, 0, 0]; x_0 = 0.
io::Dataset toy_dataset();

inline const std::vector<std::string>& toy_variants() {
  static const std::vector<std::string> v{"ensemble", "pd", "wta", "mix"};
  return v;
}

struct ToyRun {
  std::string variant;
  uint64_t seed = 0;
  Model model;
  std::vector<double> final_states;  //!< x_H of each output (K = 2)
  std::vector<float> controls;       //!< (K, H) predicted controls
};

//! Trains one variant: K = 2 outputs (ensemble: 2 single-output models with loss none), weights
//! ctrl 0.1, state 1, pairwise 1 (pd) / 0.1 (mix) with soft clip tanh(-d); AdamW lr 3e-4 (torch's
//! default weight decay 0.01), full batch, no clipping, `epochs` epochs (§10: 5000).
ToyRun train_toy(const std::string& variant, uint64_t seed, int epochs = 5000);

}  // namespace miso::nn
