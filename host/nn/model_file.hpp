// Model files: the Model <-> safetensors mapping (tensor names = the reference's state_dict; ensemble
// members under "members.<i>."), and metadata JSON under the key "miso". Also used by checkpoints,
// which add optimizer tensors and training state to the same file.
#pragma once

#include <string>

#include "host/io/safetensors.hpp"
#include "miso/nn/model.hpp"

namespace miso::nn {

constexpr int kModelFormatVersion = 1;

//! Tensor-name prefix of member m ("" for a plain Transformer).
std::string member_prefix(const Model& model, int m);
//! Adds the model's tensors and metadata to st.
void model_to_safetensors(const Model& model, io::SafeTensors& st);
//! Reads a model from st (what names the file in messages); extra tensors are refused unless their
//! names start with one of allowed_extra_prefixes (checkpoints keep optimizer state beside the model).
//! Every size in the metadata is checked against the tensors present before anything is allocated;
//! integers are read whole, weights must be finite, scalers must fit the task (check_scalers).
Model model_from_safetensors(const io::SafeTensors& st, const std::string& what,
                             const std::vector<std::string>& allowed_extra_prefixes = {});

std::string scalers_to_json(const Scalers& s);
//! Parses the scalers' JSON (strictly: no key twice); every value must be a number.
Scalers scalers_from_json(const std::string& json);
//! Throws miso::Error naming the scaler unless each is the identity (empty) or has the task's size
//! (nx or nu features) with finite means and positive finite scales.
void check_scalers(const Scalers& s, const std::string& task);

}  // namespace miso::nn
