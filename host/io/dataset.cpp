// Dataset files; see dataset.hpp.
#include "host/io/dataset.hpp"

#include <cmath>

#include "host/io/safetensors.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::io {

namespace {
constexpr const char* kFormat = "miso-dataset";
constexpr const char* kVersion = "1";

struct Field {
  const char* name;
  std::vector<float> Dataset::*member;
  int rows_extra;  // rows per instance: H + rows_extra, or 1 when -1 (current_state)
  bool state;      // feature size nx (true) or nu (false)
};
const Field kFields[] = {
    {"current_state", &Dataset::current_state, -1, true},
    {"reference", &Dataset::reference, 1, true},
    {"input_trajectory", &Dataset::input_trajectory, 0, false},
    {"state_trajectory", &Dataset::state_trajectory, 1, true},
    {"warm_start_input_trajectory", &Dataset::warm_start_input_trajectory, 0, false},
    {"warm_start_state_trajectory", &Dataset::warm_start_state_trajectory, 1, true},
};

std::vector<int64_t> field_shape(const Dataset& d, const Field& f) {
  const int64_t feat = f.state ? d.nx : d.nu;
  if (f.rows_extra < 0) return {d.n, feat};
  return {d.n, d.H + f.rows_extra, feat};
}
size_t per_instance(const Dataset& d, const Field& f) {
  const auto s = field_shape(d, f);
  size_t n = 1;
  for (size_t i = 1; i < s.size(); ++i) n *= static_cast<size_t>(s[i]);
  return n;
}
}  // namespace

Dataset make_dataset(const std::string& task, int64_t n) {
  const TaskShape s = task_shape(task);
  Dataset d;
  d.task = task;
  d.n = n;
  d.nx = s.nx;
  d.nu = s.nu;
  d.H = s.horizon;
  for (const auto& f : kFields) (d.*f.member).assign(per_instance(d, f) * static_cast<size_t>(n), 0.f);
  return d;
}

void validate_dataset(const Dataset& d) {
  const TaskShape s = task_shape(d.task);
  MISO_CHECK(d.nx == s.nx && d.nu == s.nu && d.H == s.horizon, "dataset: sizes nx=", d.nx, " nu=", d.nu, " H=", d.H,
             " do not match task '", d.task, "' (", s.nx, ", ", s.nu, ", ", s.horizon, ")");
  MISO_CHECK(d.n >= 0, "dataset: negative instance count");
  for (const auto& f : kFields) {
    const auto& v = d.*f.member;
    MISO_CHECK(v.size() == per_instance(d, f) * static_cast<size_t>(d.n), "dataset: field '", f.name, "' holds ", v.size(),
               " values, expected shape ", shape_string(field_shape(d, f)));
    for (size_t i = 0; i < v.size(); ++i)
      MISO_CHECK(std::isfinite(v[i]), "dataset: field '", f.name, "' has a non-finite value at instance ",
                 i / per_instance(d, f));
  }
  MISO_CHECK(d.episode.empty() || d.episode.size() == static_cast<size_t>(d.n), "dataset: 'episode' has ", d.episode.size(),
             " entries, expected ", d.n);
  MISO_CHECK(d.step.empty() || d.step.size() == static_cast<size_t>(d.n), "dataset: 'step' has ", d.step.size(),
             " entries, expected ", d.n);
}

Dataset load_dataset(const std::string& path, std::map<std::string, std::string>* metadata) {
  const SafeTensors st = read_safetensors(path);
  auto meta = [&](const char* key) {
    auto it = st.metadata.find(key);
    MISO_CHECK(it != st.metadata.end(), "dataset '", path, "': metadata '", key, "' is missing (not a miso dataset?)");
    return it->second;
  };
  MISO_CHECK(meta("format") == kFormat, "dataset '", path, "': format is '", meta("format"), "', expected '", kFormat, "'");
  MISO_CHECK(meta("version") == kVersion, "dataset '", path, "': unsupported version '", meta("version"), "'");
  const std::string task = meta("task");
  MISO_CHECK(st.has("current_state"), "dataset '", path, "': tensor 'current_state' is missing");
  const Tensor& cs = st.get("current_state");
  int nx = 0;
  try {
    nx = task_shape(task).nx;
  } catch (const Error& e) {
    throw Error("dataset '" + path + "': " + e.what());
  }
  // The instance count N sizes every field: it is taken from current_state only once its N x nx values
  // are there ([10^12, 0] holds no bytes and asked for terabytes).
  MISO_CHECK(cs.shape.size() == 2 && cs.shape[1] == nx, "dataset '", path, "': 'current_state' has shape ",
             shape_string(cs.shape), ", expected [N, ", nx, "] for task '", task, "'");
  Dataset d = make_dataset(task, cs.shape[0]);
  try {
    for (const auto& f : kFields) d.*f.member = st.f32(f.name, field_shape(d, f));
    if (st.has("episode")) d.episode = st.i64("episode", {d.n});
    if (st.has("step")) d.step = st.i64("step", {d.n});
    for (const auto& t : st.tensors) {
      bool known = t.name == "episode" || t.name == "step";
      for (const auto& f : kFields) known = known || t.name == f.name;
      MISO_CHECK(known, "unexpected tensor '", t.name, "'");
    }
    validate_dataset(d);
  } catch (const Error& e) {
    throw Error("dataset '" + path + "': " + e.what());
  }
  if (metadata) *metadata = st.metadata;
  return d;
}

void save_dataset(const std::string& path, const Dataset& d, const std::map<std::string, std::string>& extra_metadata) {
  validate_dataset(d);
  SafeTensors st;
  st.metadata = extra_metadata;
  for (const auto& [k, v] : std::map<std::string, std::string>{{"format", kFormat}, {"version", kVersion}, {"task", d.task}}) {
    MISO_CHECK(!extra_metadata.count(k), "save_dataset: extra metadata may not set '", k, "'");
    st.metadata[k] = v;
  }
  for (const auto& f : kFields) st.add_f32(f.name, field_shape(d, f), (d.*f.member).data());
  if (!d.episode.empty()) st.add_i64("episode", {d.n}, d.episode.data());
  if (!d.step.empty()) st.add_i64("step", {d.n}, d.step.data());
  write_safetensors(path, st);
}

void append_dataset(Dataset& into, const Dataset& more) {
  if (into.task.empty() && into.n == 0) { into = more; return; }
  MISO_CHECK(into.task == more.task, "dataset: cannot append task '", more.task, "' to '", into.task, "'");
  const bool ids = (!into.episode.empty() || into.n == 0) && !more.episode.empty();
  const bool steps = (!into.step.empty() || into.n == 0) && !more.step.empty();
  for (const auto& f : kFields) (into.*f.member).insert((into.*f.member).end(), (more.*f.member).begin(), (more.*f.member).end());
  if (ids) into.episode.insert(into.episode.end(), more.episode.begin(), more.episode.end()); else into.episode.clear();
  if (steps) into.step.insert(into.step.end(), more.step.begin(), more.step.end()); else into.step.clear();
  into.n += more.n;
}

Dataset concatenate_datasets(const std::vector<Dataset>& parts) {
  Dataset out;
  for (const auto& p : parts) append_dataset(out, p);
  return out;
}

Dataset dataset_subset(const Dataset& d, const std::vector<int64_t>& idx) {
  Dataset out = make_dataset(d.task, static_cast<int64_t>(idx.size()));
  for (const auto& f : kFields) {
    const size_t m = per_instance(d, f);
    const auto& src = d.*f.member;
    auto& dst = out.*f.member;
    for (size_t i = 0; i < idx.size(); ++i) {
      MISO_CHECK(idx[i] >= 0 && idx[i] < d.n, "dataset_subset: index ", idx[i], " out of range [0, ", d.n, ")");
      std::copy(src.begin() + static_cast<std::ptrdiff_t>(idx[i] * m), src.begin() + static_cast<std::ptrdiff_t>((idx[i] + 1) * m),
                dst.begin() + static_cast<std::ptrdiff_t>(i * m));
    }
  }
  if (!d.episode.empty()) for (int64_t i : idx) out.episode.push_back(d.episode[i]);
  if (!d.step.empty()) for (int64_t i : idx) out.step.push_back(d.step[i]);
  return out;
}

}  // namespace miso::io
