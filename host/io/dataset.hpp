// Training data for the Transformer: one row per problem instance, written by `miso datagen` and read
// by `miso train`. On disk a safetensors file with float32 fields (names below), optional int64
// episode/step, and metadata {"format": "miso-dataset", "version": "1", "task": name}.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace miso::io {

struct Dataset {
  std::string task;  //!< a builtin task name; fixes nx, nu, H
  int64_t n = 0;     //!< number of instances N
  int nx = 0, nu = 0, H = 0;
  std::vector<float> current_state;                //!< (N, nx)
  std::vector<float> reference;                    //!< (N, H+1, nx) goal broadcast to every row for goal tasks
  std::vector<float> input_trajectory;             //!< (N, H, nu) oracle controls
  std::vector<float> state_trajectory;             //!< (N, H+1, nx) oracle states, row 0 = current state
  std::vector<float> warm_start_input_trajectory;  //!< (N, H, nu)
  std::vector<float> warm_start_state_trajectory;  //!< (N, H+1, nx)
  std::vector<int64_t> episode, step;              //!< (N) each, or empty when absent
};

//! A zero-filled dataset of n instances of `task` (sizes from task_shape(task)).
Dataset make_dataset(const std::string& task, int64_t n);
//! Throws miso::Error naming the field when a size is wrong or a value is not finite.
void validate_dataset(const Dataset& d);
//! Reads and validates a dataset file (format, version, task, every field's dtype and shape; the
//! instance count only once current_state's values are there). metadata, unless nullptr, receives
//! the file's string metadata (datagen's checkpoint keeps its options there).
Dataset load_dataset(const std::string& path, std::map<std::string, std::string>* metadata = nullptr);
//! Validates, then writes atomically, with extra_metadata beside the format keys.
void save_dataset(const std::string& path, const Dataset& d, const std::map<std::string, std::string>& extra_metadata = {});
//! Appends `more` to `into` (same task; episode/step kept only if both have them). For shard merging.
void append_dataset(Dataset& into, const Dataset& more);
Dataset concatenate_datasets(const std::vector<Dataset>& parts);
//! The instances idx[0], idx[1], ... in that order.
Dataset dataset_subset(const Dataset& d, const std::vector<int64_t>& idx);

}  // namespace miso::io
