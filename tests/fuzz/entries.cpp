// The fuzz targets' entry functions; see entries.hpp and tests/fuzz/README.md.
#include "entries.hpp"

#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <typeinfo>

#include "host/io/safetensors.hpp"
#include "host/nn/model_file.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/problem_file.hpp"
#include "miso/task_registry.hpp"

namespace miso::fuzz {

namespace {

// A broken property after an accepted load: as much a find as a crash.
[[noreturn]] void property_failed(const char* target, const std::string& what) {
  std::fprintf(stderr, "miso fuzz [%s]: property failed: %s\n", target, what.c_str());
  std::fflush(stderr);
  std::abort();
}
#define MISO_FUZZ_REQUIRE(target, cond, ...) \
  do {                                       \
    if (!(cond)) property_failed(target, ::miso::detail::concat(__VA_ARGS__)); \
  } while (0)

// The loaders that take a path read the input from an in-memory file (memfd) through
// /proc/self/fd/N, so the target runs the very read path the tools run, at memory speed.
class MemFile {
 public:
  MemFile() {
    fd_ = ::memfd_create("miso-fuzz", 0);
    if (fd_ < 0) {
      std::perror("miso fuzz: memfd_create");
      std::abort();
    }
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  const std::string& write(const uint8_t* data, size_t size) {
    if (::ftruncate(fd_, 0) != 0) std::abort();
    size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd_, data + done, size - done, static_cast<off_t>(done));
      if (n <= 0) std::abort();
      done += static_cast<size_t>(n);
    }
    return path_;
  }

 private:
  int fd_ = -1;
  std::string path_;
};

MemFile& mem_file() {
  static MemFile f;
  return f;
}

std::vector<uint8_t> bytes_of(const uint8_t* data, size_t size) { return std::vector<uint8_t>(data, data + size); }

bool same_tensors(const io::SafeTensors& a, const io::SafeTensors& b) {
  if (a.metadata != b.metadata || a.tensors.size() != b.tensors.size()) return false;
  for (size_t i = 0; i < a.tensors.size(); ++i) {
    const io::Tensor &x = a.tensors[i], &y = b.tensors[i];
    if (x.name != y.name || x.dtype != y.dtype || x.shape != y.shape || x.bytes != y.bytes) return false;
  }
  return true;
}

// safetensors: parse_safetensors (read_safetensors minus the file read). Accepted files must
// serialize and parse back to the same tensors and metadata, and every typed read must agree with
// the tensor's size.
void safetensors_entry(const uint8_t* data, size_t size) {
  const io::SafeTensors st = io::parse_safetensors(bytes_of(data, size), "fuzz input");
  const io::SafeTensors again = io::parse_safetensors(io::serialize_safetensors(st), "fuzz input (rewritten)");
  MISO_FUZZ_REQUIRE("safetensors", same_tensors(st, again), "serialize + parse does not give the file's tensors back");
  for (const auto& t : st.tensors) {
    MISO_FUZZ_REQUIRE("safetensors", t.bytes.size() == static_cast<size_t>(t.numel()) * io::dtype_size(t.dtype),
                      "tensor '", t.name, "' holds ", t.bytes.size(), " bytes for ", t.numel(), " elements");
    if (t.dtype == io::Dtype::F32 || t.dtype == io::Dtype::F64) {
      const auto v = st.as_f64(t.name, t.shape);
      MISO_FUZZ_REQUIRE("safetensors", static_cast<int64_t>(v.size()) == t.numel(), "as_f64 of '", t.name, "'");
    } else if (t.dtype == io::Dtype::I64) {
      const auto v = st.i64(t.name, t.shape);
      MISO_FUZZ_REQUIRE("safetensors", static_cast<int64_t>(v.size()) == t.numel(), "i64 of '", t.name, "'");
    }
  }
}

std::string describe(const nn::Model& m) {
  const nn::TransformerConfig& c = m.config;
  return detail::concat("{task ", m.task, ", kind ", static_cast<int>(m.kind), ", members ", m.members.size(), ", n_layer ",
                        c.n_layer, ", n_head ", c.n_head, ", n_embd ", c.n_embd, ", dropout ", c.dropout, ", src_dim ", c.src_dim,
                        ", src_len ", c.src_len, ", out_dim ", c.out_dim, ", K ", c.K, ", tanh ", c.output_tanh, ", loss ",
                        nn::loss_kind_name(m.loss), "}");
}

// model: model_from_safetensors(parse_safetensors(bytes)), which is load_model's path. A model that
// loads must save and load back to the same weights and architecture, and must run: one problem
// through predict_candidates (the `miso predict` path) with the task's sizes.
void model_entry(const uint8_t* data, size_t size) {
  const io::SafeTensors st = io::parse_safetensors(bytes_of(data, size), "fuzz model");
  const nn::Model m = nn::model_from_safetensors(st, "fuzz model");
  io::SafeTensors out;
  nn::model_to_safetensors(m, out);
  const nn::Model back = nn::model_from_safetensors(io::parse_safetensors(io::serialize_safetensors(out), "fuzz model (saved)"),
                                                    "fuzz model (saved)");
  MISO_FUZZ_REQUIRE("model", describe(back) == describe(m), "save + load does not give the model back: loaded ", describe(m),
                    ", saved and loaded again ", describe(back));
  bool same_bits = back.members.size() == m.members.size();
  for (size_t i = 0; same_bits && i < m.members.size(); ++i)  // bits: NaN weights are NaN again
    same_bits = back.members[i].size() == m.members[i].size() &&
                std::memcmp(back.members[i].data(), m.members[i].data(), m.members[i].size() * sizeof(float)) == 0;
  MISO_FUZZ_REQUIRE("model", same_bits, "save + load changes the weights");
  const TaskShape ts = task_shape(m.task);
  std::vector<float> x0(ts.nx, 0.1f), ref(static_cast<size_t>(ts.horizon + 1) * ts.nx, 0.2f),
      wsu(static_cast<size_t>(ts.horizon) * ts.nu, 0.f), wsx(static_cast<size_t>(ts.horizon + 1) * ts.nx, 0.1f);
  const std::vector<float> c = nn::predict_candidates(m, x0.data(), ref.data(), wsu.data(), wsx.data(), 1);
  MISO_FUZZ_REQUIRE("model", c.size() == static_cast<size_t>(m.candidates()) * ts.horizon * ts.nu, "predict_candidates returned ",
                    c.size(), " values for K ", m.candidates(), " x H ", ts.horizon, " x NU ", ts.nu);
}

// dataset: io::load_dataset on the input (the `miso train` / `datagen merge` path). An accepted
// dataset must validate, and subset + concatenate must keep every field's size.
void dataset_entry(const uint8_t* data, size_t size) {
  const io::Dataset d = io::load_dataset(mem_file().write(data, size));
  io::validate_dataset(d);
  std::vector<int64_t> idx;
  for (int64_t i = d.n - 1; i >= 0 && idx.size() < 4; --i) idx.push_back(i);
  const io::Dataset both = io::concatenate_datasets({io::dataset_subset(d, idx), io::dataset_subset(d, idx)});
  io::validate_dataset(both);
  MISO_FUZZ_REQUIRE("dataset", both.n == 2 * static_cast<int64_t>(idx.size()), "concatenated ", both.n, " instances");
}

// checkpoint: nn::train_model resuming from the input (TrainOptions::resume, the `miso train
// --resume` path: metadata, options check, model, best model and AdamW state), with no epoch left
// to run, so the whole resume is exercised and nothing is trained or written.
void checkpoint_entry(const uint8_t* data, size_t size) {
  if (size == 0) return;
  nn::TrainOptions o = checkpoint_options(data[0] & 1);
  o.resume = mem_file().write(data + 1, size - 1);
  o.stop_after_epochs = 0;
  const nn::TrainResult r = nn::train_model(checkpoint_dataset(), o);
  MISO_FUZZ_REQUIRE("checkpoint", r.epochs_done >= 0 && r.epochs_done <= o.epochs, "resumed at epoch ", r.epochs_done, " of ",
                    o.epochs);
  MISO_FUZZ_REQUIRE("checkpoint", static_cast<int>(r.last.members.size()) == o.members, "resumed model has ",
                    r.last.members.size(), " members");
}

// problems: read_problem_file (read_json_file + parse_problem_file, the `miso solve` path). An
// accepted file must write (problems_to_json) and parse back to the same states, references and ids.
void problems_entry(const uint8_t* data, size_t size) {
  const ProblemFile f = read_problem_file(mem_file().write(data, size));
  const auto& pb = f.problems;
  const TaskShape ts = task_shape(pb.task);
  MISO_FUZZ_REQUIRE("problems", pb.x0.size() == static_cast<size_t>(pb.B) * ts.nx &&
                                    pb.reference.size() == static_cast<size_t>(pb.B) * (ts.horizon + 1) * ts.nx &&
                                    f.candidates.size() == static_cast<size_t>(pb.B) * f.K * ts.horizon * ts.nu,
                    "array sizes do not match B ", pb.B, ", K ", f.K);
  const ProblemFile back = parse_problem_file(problems_to_json(pb), "fuzz problems (rewritten)");
  MISO_FUZZ_REQUIRE("problems", back.problems.task == pb.task && back.problems.B == pb.B && back.problems.x0 == pb.x0 &&
                                    back.problems.reference == pb.reference && back.problems.ids == pb.ids,
                    "problems_to_json + parse does not give the problems back");
}

}  // namespace

const std::vector<Target>& targets() {
  static const std::vector<Target> t = {
      {"safetensors", safetensors_entry, "io::parse_safetensors, then serialize + parse back"},
      {"model", model_entry, "nn::model_from_safetensors, save + load back, predict_candidates"},
      {"dataset", dataset_entry, "io::load_dataset (from an in-memory file)"},
      {"checkpoint", checkpoint_entry, "nn::train_model --resume from the input, zero epochs"},
      {"problems", problems_entry, "read_problem_file (from an in-memory file), problems_to_json + parse back"},
  };
  return t;
}

const Target& find_target(const std::string& name) {
  for (const auto& t : targets())
    if (name == t.name) return t;
  throw Error("unknown fuzz target '" + name + "' (safetensors, model, dataset, checkpoint, problems)");
}

std::string run_one(const Target& t, const uint8_t* data, size_t size) {
  try {
    t.run(data, size);
  } catch (const Error& e) {
    return e.what();  // refused with a message: the expected outcome for a bad input
  } catch (const std::exception& e) {
    std::fprintf(stderr, "miso fuzz [%s]: an exception other than miso::Error escaped the loader: %s: %s\n", t.name,
                 typeid(e).name(), e.what());
    std::fflush(stderr);
    std::abort();
  }
  return "";
}

const io::Dataset& checkpoint_dataset() {
  static const io::Dataset d = [] {
    io::Dataset x = io::make_dataset("cartpole", 12);
    int i = 0;
    for (auto* v : {&x.current_state, &x.reference, &x.input_trajectory, &x.state_trajectory, &x.warm_start_input_trajectory,
                    &x.warm_start_state_trajectory})
      for (float& f : *v) f = static_cast<float>(std::sin(0.37 * ++i));
    return x;
  }();
  return d;
}

nn::TrainOptions checkpoint_options(int run) {
  nn::TrainOptions o;
  o.task = "cartpole";
  const bool ensemble = run == 1;
  o.config = nn::default_config("cartpole", ensemble ? 1 : 2);
  o.config.n_layer = 1;
  o.config.n_head = 2;
  o.config.n_embd = 4;
  o.kind = ensemble ? nn::ModelKind::Ensemble : nn::ModelKind::Transformer;
  o.members = ensemble ? 2 : 1;
  o.loss = ensemble ? nn::LossKind::None : nn::LossKind::Wta;
  o.weights = nn::default_loss_weights("cartpole", o.loss);
  o.epochs = 2;
  o.batch = 4;
  o.lr = 1e-3;
  o.seed = 7;
  o.val_every = 1;
  return o;
}

}  // namespace miso::fuzz
