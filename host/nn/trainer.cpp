// The training loop; see trainer.hpp.
#include "host/nn/trainer.hpp"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <nlohmann/json.hpp>

#include "host/io/json_checked.hpp"
#include "host/io/safetensors.hpp"
#include "host/nn/adamw.hpp"
#include "host/nn/model_file.hpp"
#include "host/nn/scaler.hpp"
#include "host/nn/train_engine.hpp"
#include "host/nn/transformer.hpp"
#include "kernels/common/splitmix64.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

using nlohmann::json;

double default_learning_rate(const std::string& task) { return find_task(task).traits.learning_rate; }

namespace {

//! Fisher-Yates with splitmix64 seeded by (seed, a, b): the same permutation on every platform.
void shuffle(std::vector<int64_t>& v, uint64_t seed, uint64_t a, uint64_t b) {
  uint64_t s = seed * 0x2545F4914F6CDD1Dull ^ (a + 1) * 0x9E3779B97F4A7C15ull ^ (b + 7) * 0xD1B54A32D192ED03ull;
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[splitmix64_next(s) % i]);
}

struct Batch {
  std::vector<float> src, us, xs, y, u, du;
};

// Gathers instances idx[begin, end) into the batch buffers.
void gather(const io::Dataset& d, const std::vector<float>& feats, int src_dim, const std::vector<int64_t>& idx, size_t begin,
            size_t end, Batch& b) {
  const size_t n = end - begin, T = d.H, fs = T * src_dim, us = T * d.nu, xs = (T + 1) * d.nx;
  b.src.resize(n * fs);
  b.us.resize(n * us);
  b.xs.resize(n * xs);
  for (size_t i = 0; i < n; ++i) {
    const size_t j = static_cast<size_t>(idx[begin + i]);
    std::copy(feats.begin() + j * fs, feats.begin() + (j + 1) * fs, b.src.begin() + i * fs);
    std::copy(d.input_trajectory.begin() + j * us, d.input_trajectory.begin() + (j + 1) * us, b.us.begin() + i * us);
    std::copy(d.state_trajectory.begin() + j * xs, d.state_trajectory.begin() + (j + 1) * xs, b.xs.begin() + i * xs);
  }
}

// y (B, T, K, nu) standardized -> u physical.
void to_physical(const Scaler& s, const std::vector<float>& y, int nu, std::vector<float>& u) {
  u.resize(y.size());
  for (size_t i = 0; i < y.size(); ++i) u[i] = static_cast<float>(destandardize(s, y[i], static_cast<int>(i % nu)));
}

LossTerms validate_on_cpu(const io::Dataset& d, const std::vector<float>& feats, const Model& m, const std::vector<int64_t>& val_idx,
                   const TrainOptions& o) {
  LossTerms sum;
  Batch b;
  const int K = m.candidates(), nu = d.nu;
  for (size_t begin = 0; begin < val_idx.size(); begin += static_cast<size_t>(o.batch)) {
    const size_t end = std::min(val_idx.size(), begin + static_cast<size_t>(o.batch));
    const int n = static_cast<int>(end - begin);
    gather(d, feats, m.config.src_dim, val_idx, begin, end, b);
    b.y.resize(static_cast<size_t>(n) * d.H * K * nu);
    model_forward(m, b.src.data(), n, b.y.data());
    to_physical(m.scalers.input_trajectory, b.y, nu, b.u);
    const LossTerms r = miso_loss<float>(d.task, o.loss, o.weights, b.u.data(), b.us.data(), b.xs.data(), n, K, nullptr);
    sum.add_scaled(r, n);
  }
  const double N = static_cast<double>(val_idx.size());
  if (N > 0) sum.divide(N);
  return sum;
}

json options_json(const TrainOptions& o, int64_t n_train, int64_t n_val) {
  return {{"epochs", o.epochs}, {"batch", o.batch}, {"lr", o.lr}, {"weight_decay", o.weight_decay}, {"clip", o.clip},
          {"seed", o.seed}, {"val_fraction", o.val_fraction}, {"val_every", o.val_every}, {"standardize", o.standardize},
          {"members", o.members}, {"n_train", n_train}, {"n_val", n_val},
          {"selection", o.weights.state != 0 ? "val_state" : "val_total"}};
}

io::SafeTensors prefixed(const io::SafeTensors& st, const std::string& prefix) {
  io::SafeTensors out;
  out.metadata = st.metadata;
  for (const auto& t : st.tensors)
    if (t.name.rfind(prefix, 0) == 0) {
      io::Tensor c = t;
      c.name = t.name.substr(prefix.size());
      out.tensors.push_back(std::move(c));
    }
  return out;
}

// The trainer's arithmetic on the CPU: host/nn/layers.cpp's Eigen products, the task's CPU loss.
class CpuTrainEngine final : public TrainEngine {
 public:
  explicit CpuTrainEngine(const TrainEngineInputs& in) : in_(in), specs_(param_layout(in.options.config)) {
    grads_.resize(static_cast<size_t>(param_count(in.options.config)));
  }

  LossTerms train_step(int m, const std::vector<int64_t>& order, size_t begin, size_t end, size_t lo, size_t hi,
                       const DropoutRng& drop) override {
    const TrainOptions& o = in_.options;
    const DataParallel& dp = o.data_parallel;
    const TransformerConfig& c = o.config;
    const io::Dataset& data = in_.data;
    const int K = c.K, nu = data.nu, T = data.H, n = static_cast<int>(hi - lo);
    float* params = in_.model.members[m].data();
    LossTerms r;
    if (n > 0) {
      gather(data, in_.feats, c.src_dim, order, lo, hi, b_);
      b_.y.resize(static_cast<size_t>(n) * T * K * nu);
      transformer_forward(c, params, b_.src.data(), n, b_.y.data(), ctx_, &drop);
      to_physical(in_.model.scalers.input_trajectory, b_.y, nu, b_.u);
      b_.du.resize(b_.u.size());
      r = miso_loss<float>(o.task, o.loss, o.weights, b_.u.data(), b_.us.data(), b_.xs.data(), n, K, b_.du.data());
      const Scaler& su = in_.model.scalers.input_trajectory;
      if (!su.scale.empty())
        for (size_t i = 0; i < b_.du.size(); ++i) b_.du[i] *= static_cast<float>(su.scale[i % nu]);
      // This rank's loss is a mean over its slice, so its gradient is weighted by the slice's share
      // before the ranks' gradients are summed.
      if (dp.size > 1) {
        const float share = static_cast<float>(static_cast<double>(n) / static_cast<double>(end - begin));
        for (float& g : b_.du) g *= share;
      }
      transformer_backward(c, params, ctx_, b_.du.data(), grads_.data(), GradientMode::Overwrite);
    } else {
      std::fill(grads_.begin(), grads_.end(), 0.f);
    }
    const int64_t P = static_cast<int64_t>(grads_.size());
    if (dp.sum_gradients) dp.sum_gradients(grads_.data(), P);  // the batch's gradient is complete after this
    clip_grad_norm(grads_.data(), P, o.clip);
    const AdamWOptions aopt{o.lr, 0.9, 0.999, 1e-8, o.weight_decay};
    adamw_step(aopt, in_.adam[m], params, grads_.data(), specs_);
    return r;
  }

  LossTerms validate(const std::vector<int64_t>& idx) override {
    return validate_on_cpu(in_.data, in_.feats, in_.model, idx, in_.options);
  }
  void sync_to_host() override {}
  const char* name() const override { return "cpu"; }

 private:
  TrainEngineInputs in_;
  std::vector<ParamSpec> specs_;
  TransformerContext<float> ctx_;
  Batch b_;
  std::vector<float> grads_;
};

TrainEngineFactory& cuda_engine_factory() {
  static TrainEngineFactory f;
  return f;
}

}  // namespace

std::unique_ptr<TrainEngine> make_cpu_train_engine(const TrainEngineInputs& in) { return std::make_unique<CpuTrainEngine>(in); }
void set_cuda_train_engine(TrainEngineFactory factory) { cuda_engine_factory() = std::move(factory); }
bool has_cuda_train_engine() { return static_cast<bool>(cuda_engine_factory()); }

TrainResult train_model(const io::Dataset& data, const TrainOptions& o) {
  io::validate_dataset(data);
  MISO_CHECK(data.task == o.task, "train: dataset task '", data.task, "' != '", o.task, "'");
  MISO_CHECK(data.n >= 1, "train: the dataset is empty");
  MISO_CHECK(o.batch >= 1 && o.epochs >= 1, "train: batch and epochs must be positive");
  MISO_CHECK(o.val_fraction >= 0 && o.val_fraction < 1, "train: val_fraction must be in [0, 1)");
  MISO_CHECK(o.kind == ModelKind::Transformer || o.config.K == 1, "train: ensemble members are single-output (K = 1)");
  const DataParallel& dp = o.data_parallel;
  MISO_CHECK(dp.size >= 1 && dp.rank >= 0 && dp.rank < dp.size, "train: data-parallel rank ", dp.rank, " of ", dp.size);
  MISO_CHECK(dp.size == 1 || (dp.sum_gradients && dp.sum_values), "train: data parallelism over ", dp.size,
             " ranks needs sum_gradients and sum_values");
  const auto t_start = std::chrono::steady_clock::now();

  // Split (seeded), scalers on the training part, features for every instance.
  std::vector<int64_t> all(static_cast<size_t>(data.n));
  for (int64_t i = 0; i < data.n; ++i) all[i] = i;
  shuffle(all, o.seed, 0xC0FFEE, 0);
  const int64_t n_val = static_cast<int64_t>(std::floor(static_cast<double>(data.n) * o.val_fraction));
  const std::vector<int64_t> train_idx(all.begin(), all.end() - n_val), val_idx(all.end() - n_val, all.end());
  MISO_CHECK(!train_idx.empty(), "train: no training instances after the split");

  Model model = make_model(o.task, o.config, o.kind, o.members, o.seed);
  model.loss = o.loss;
  model.weights = o.weights;
  if (o.standardize) model.scalers = fit_scalers(data, train_idx);

  const auto specs = param_layout(o.config);
  const int64_t P = param_count(o.config);
  const int M = o.members;
  std::vector<AdamWState> adam(M, make_adamw_state(P));
  Model best = model;
  double best_score = INFINITY;
  int best_epoch = 0, start_epoch = 0;
  json history = json::array();
  const json opts = options_json(o, static_cast<int64_t>(train_idx.size()), n_val);

  if (!o.resume.empty()) try {
    const io::SafeTensors ck = io::read_safetensors(o.resume);
    auto it = ck.metadata.find("miso_train");
    MISO_CHECK(it != ck.metadata.end(), "resume: '", o.resume, "' is not a miso training checkpoint");
    const std::string where = "resume: checkpoint '" + o.resume + "'";
    const json st = io::parse_json_strict(it->second, where + " metadata 'miso_train'");
    const json saved = st.at("options");
    for (const char* k : {"batch", "lr", "weight_decay", "clip", "seed", "val_fraction", "val_every", "members", "n_train", "n_val"})
      MISO_CHECK(saved.at(k) == opts.at(k), "resume: checkpoint option '", k, "' = ", saved.at(k).dump(), " differs from ", opts.at(k).dump());
    const Model ckm = model_from_safetensors(ck, "checkpoint '" + o.resume + "'", {"optim.", "best."});
    MISO_CHECK(ckm.task == o.task && ckm.config.K == o.config.K && ckm.config.n_layer == o.config.n_layer &&
                   ckm.config.n_embd == o.config.n_embd && ckm.loss == o.loss && static_cast<int>(ckm.members.size()) == M,
               "resume: the checkpoint's model (task, K, layers, width, loss, members) differs from the requested one");
    model.members = ckm.members;
    model.scalers = ckm.scalers;
    best = model_from_safetensors(prefixed(ck, "best."), "checkpoint '" + o.resume + "' (best)");
    // Integers whole and in range (get<int>() read 2^32 + 2 epochs as 2); AdamW moments finite, v >= 0.
    MISO_CHECK(st.at("steps").is_array() && st.at("steps").size() == static_cast<size_t>(M), where, ": 'steps' must list ", M,
               " step counts");
    for (int m = 0; m < M; ++m) {
      const std::string mp = member_prefix(model, m);
      adam[m].step = io::json_integer(st.at("steps").at(m), 0, INT64_MAX, where + ": steps[" + std::to_string(m) + "]");
      for (const auto& p : specs) {
        const std::string mn = "optim.m." + mp + p.name, vn = "optim.v." + mp + p.name;
        const auto mv = ck.f32(mn, p.shape), vv = ck.f32(vn, p.shape);
        for (size_t k = 0; k < mv.size(); ++k) {
          MISO_CHECK(std::isfinite(mv[k]), where, ": tensor '", mn, "' holds a non-finite value (", mv[k], ") at index ", k);
          MISO_CHECK(std::isfinite(vv[k]) && vv[k] >= 0, where, ": tensor '", vn, "' holds ", vv[k], " at index ", k,
                     " (a second moment must be finite and >= 0)");
        }
        std::copy(mv.begin(), mv.end(), adam[m].m.begin() + p.offset);
        std::copy(vv.begin(), vv.end(), adam[m].v.begin() + p.offset);
      }
    }
    start_epoch = static_cast<int>(io::json_integer(st, "epochs_done", 0, INT_MAX, where + ": epochs_done"));
    MISO_CHECK(start_epoch <= o.epochs, "resume: the checkpoint has ", start_epoch, " epochs, more than the requested ", o.epochs);
    const json& score = st.at("best_score");
    MISO_CHECK(score.is_null() || (score.is_number() && std::isfinite(score.get<double>())), where,
               ": best_score must be a finite number or null (got ", score.dump(), ")");
    best_score = score.is_null() ? INFINITY : score.get<double>();
    best_epoch = static_cast<int>(io::json_integer(st, "best_epoch", 0, start_epoch, where + ": best_epoch"));
    history = st.at("history");
    MISO_CHECK(history.is_array(), where, ": history must be an array");
  } catch (const json::exception& e) {  // a field missing or of the wrong type
    throw Error("resume: checkpoint '" + o.resume + "': invalid training metadata (" + e.what() + ")");
  }

  std::vector<float> feats(static_cast<size_t>(data.n) * o.config.src_len * o.config.src_dim);
  build_features(o.task, model.scalers, o.config, data.reference.data(), data.warm_start_input_trajectory.data(),
                 data.warm_start_state_trajectory.data(), static_cast<int>(data.n), feats.data());

  auto training_json = [&](int epochs_done) {
    json j = opts;
    j["epochs_done"] = epochs_done;
    j["best_epoch"] = best_epoch;
    j["history"] = history;
    return j.dump();
  };
  // The epoch of the checkpoint file at o.checkpoint that this call knows to be good (-1: none).
  int checkpoint_epoch = !o.resume.empty() && o.resume == o.checkpoint ? start_epoch : -1;
  auto save_checkpoint = [&](int epochs_done) {
    if (o.checkpoint.empty()) return;
    io::SafeTensors ck;
    model.training_json = training_json(epochs_done);
    model_to_safetensors(model, ck);
    io::SafeTensors bst;
    model_to_safetensors(best, bst);
    for (auto& t : bst.tensors) { t.name = "best." + t.name; ck.tensors.push_back(std::move(t)); }
    json steps = json::array();
    for (int m = 0; m < M; ++m) {
      const std::string mp = member_prefix(model, m);
      for (const auto& p : specs) {
        ck.add_f32("optim.m." + mp + p.name, p.shape, adam[m].m.data() + p.offset);
        ck.add_f32("optim.v." + mp + p.name, p.shape, adam[m].v.data() + p.offset);
      }
      steps.push_back(adam[m].step);
    }
    ck.metadata["miso_train"] = json{{"options", opts}, {"epochs_done", epochs_done}, {"steps", steps},
                                     {"best_score", std::isfinite(best_score) ? json(best_score) : json(nullptr)},
                                     {"best_epoch", best_epoch}, {"history", history}}.dump();
    io::write_safetensors(o.checkpoint, ck);
    checkpoint_epoch = epochs_done;
  };

  TrainResult result;
  const TrainEngineInputs engine_inputs{data, feats, model, adam, o};
  std::unique_ptr<TrainEngine> engine;
  if (o.backend == Backend::Cuda) {
    MISO_CHECK(has_cuda_train_engine(), "train: backend cuda requested, but this build has no CUDA training engine "
               "(build with -DMISO_CUDA=ON and call miso::cuda::register_backend())");
    engine = cuda_engine_factory()(engine_inputs);
  } else {
    engine = make_cpu_train_engine(engine_inputs);
  }
  int64_t samples_this_call = 0;
  double seconds_this_call = 0;
  const int last_epoch = o.stop_after_epochs >= 0 ? std::min(o.epochs, start_epoch + o.stop_after_epochs) : o.epochs;

  for (int e = start_epoch; e < last_epoch; ++e) {
    const auto t0 = std::chrono::steady_clock::now();
    double loss_sum = 0;
    int64_t loss_n = 0;
    for (int m = 0; m < M; ++m) {
      std::vector<int64_t> order = train_idx;
      shuffle(order, o.seed, static_cast<uint64_t>(m), static_cast<uint64_t>(e));
      for (size_t begin = 0; begin < order.size(); begin += static_cast<size_t>(o.batch)) {
        const size_t end = std::min(order.size(), begin + static_cast<size_t>(o.batch));
        // This rank's slice [lo, hi) of the batch.
        const size_t lo = begin + static_cast<size_t>(end - begin) * dp.rank / dp.size;
        const size_t hi = begin + static_cast<size_t>(end - begin) * (dp.rank + 1) / dp.size;
        const DropoutRng drop{o.seed * 1000003ull + static_cast<uint64_t>(m), static_cast<uint32_t>(adam[m].step),
                              static_cast<int64_t>(lo - begin)};
        const LossTerms r = engine->train_step(m, order, begin, end, lo, hi, drop);
        MISO_CHECK(std::isfinite(r.total), "train: the loss became non-finite at epoch ", e + 1);
        loss_sum += r.total * static_cast<double>(hi - lo);
        loss_n += static_cast<int64_t>(hi - lo);
      }
    }
    if (dp.sum_values) {
      double sums[2] = {loss_sum, static_cast<double>(loss_n)};
      dp.sum_values(sums, 2);
      loss_sum = sums[0];
      loss_n = static_cast<int64_t>(sums[1]);
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    samples_this_call += loss_n;
    seconds_this_call += dt;

    EpochReport rep;
    rep.epoch = e + 1;
    rep.epochs = o.epochs;
    rep.train_loss = loss_sum / static_cast<double>(loss_n);
    rep.samples_per_s = static_cast<double>(loss_n) / std::max(dt, 1e-9);
    const bool validate_now = e == 0 || (e + 1) % o.val_every == 0 || e + 1 == o.epochs;
    if (validate_now) engine->sync_to_host();  // the model is copied, validated and checkpointed below
    if (validate_now && n_val > 0) {
      rep.validated = true;
      rep.val = engine->validate(val_idx);
      const double score = o.weights.state != 0 ? rep.val.state : rep.val.total;
      // Stop before this epoch writes anything: the last checkpoint stays the last good one.
      MISO_CHECK(std::isfinite(rep.val.total) && std::isfinite(score), "train: the validation loss became non-finite (total ",
                 rep.val.total, ", state ", rep.val.state, ") at epoch ", e + 1, "; stopped",
                 checkpoint_epoch >= 0 ? "; the checkpoint '" + o.checkpoint + "' of epoch " + std::to_string(checkpoint_epoch) + " is kept"
                 : o.checkpoint.empty() ? std::string() : "; no checkpoint was written");
      if (score < best_score) {
        best_score = score;
        best_epoch = e + 1;
        best = model;
        rep.improved = true;
      }
      history.push_back({{"epoch", e + 1}, {"train_loss", rep.train_loss}, {"val_total", rep.val.total}, {"val_ctrl", rep.val.ctrl},
                         {"val_state", rep.val.state}, {"val_pd", rep.val.pd}});
    } else if (n_val == 0 && e + 1 == o.epochs) {
      best = model;
      best_epoch = e + 1;
      rep.improved = true;
      history.push_back({{"epoch", e + 1}, {"train_loss", rep.train_loss}});
    }
    if (rep.improved) {
      best.training_json = training_json(e + 1);
      if (!o.best_out.empty()) save_model(o.best_out, best);
    }
    rep.elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    const double epoch_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const bool out_of_time = e + 1 < last_epoch && ((o.time_limit_s > 0 && rep.elapsed_s + epoch_s > o.time_limit_s) ||
                                                    (o.stop_requested && o.stop_requested()));
    if (out_of_time && !validate_now) engine->sync_to_host();
    if (validate_now || out_of_time) save_checkpoint(e + 1);
    rep.eta_s = seconds_this_call / static_cast<double>(e + 1 - start_epoch) * (o.epochs - e - 1);
    if (o.progress) o.progress(rep);
    result.history.push_back(rep);
    result.epochs_done = e + 1;
    if (out_of_time) break;
  }
  engine->sync_to_host();
  if (result.epochs_done == 0) result.epochs_done = start_epoch;
  model.training_json = training_json(result.epochs_done);
  result.last = model;
  result.best = best;
  // The whole run's record, not the one of the epoch the best was found at: an interrupted and
  // resumed run then writes the same bytes as an uninterrupted one.
  result.best.training_json = model.training_json;
  result.complete = result.epochs_done == o.epochs;
  result.samples_per_s = static_cast<double>(samples_this_call) / std::max(seconds_this_call, 1e-9);
  return result;
}

}  // namespace miso::nn
