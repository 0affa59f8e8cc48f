// `miso predict`: problems JSON in, the model's K candidate control sequences per problem out (physical
// units), written as the same problems document with "candidates" filled in, so `miso solve` reads it.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "command_registry.hpp"
#include "host/io/safetensors.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/task_registry.hpp"

namespace {

using nlohmann::json;

// Reads `n` numbers from the array j into out.
void read_vec(const json& j, int n, const std::string& what, float* out) {
  MISO_CHECK(j.is_array() && static_cast<int>(j.size()) == n, what, ": expected ", n, " numbers");
  for (int c = 0; c < n; ++c) {
    MISO_CHECK(j[c].is_number(), what, "[", c, "] is not a number");
    out[c] = j[c].get<float>();
  }
}

// Reads a `rows` x `cols` matrix from j into out.
void read_rows(const json& j, int rows, int cols, const std::string& what, float* out) {
  MISO_CHECK(j.is_array() && static_cast<int>(j.size()) == rows, what, ": expected ", rows, " rows");
  for (int r = 0; r < rows; ++r) {
    const json& row = j[r];
    MISO_CHECK(row.is_array() && static_cast<int>(row.size()) == cols, what, "[", r, "]: expected ", cols, " numbers");
    for (int c = 0; c < cols; ++c) {
      MISO_CHECK(row[c].is_number(), what, "[", r, "][", c, "] is not a number");
      out[r * cols + c] = row[c].get<float>();
    }
  }
}

struct PredictFlags {
  std::string model, problems, out;
};

std::function<int()> setup_predict(CLI::App& sub);

MISO_COMMAND("predict",
             "Predict K initial solutions per problem with a trained model. IN: the `miso solve` problems JSON "
             "{\"task\", \"problems\": [{\"state\", \"goal\" | \"reference\", \"warm_start\": {\"controls\", "
             "\"states\"}}]} (the warm start is the network input; zeros when absent). OUT: the same document "
             "with \"candidates\": [K x H x NU] per problem, ready for `miso solve`.",
             setup_predict);

std::function<int()> setup_predict(CLI::App& sub) {
  auto f = std::make_shared<PredictFlags>();
  sub.add_option("--model", f->model, "model file (safetensors)")->required();
  sub.add_option("--problems", f->problems, "problems JSON")->required();
  sub.add_option("--out", f->out, "output problems JSON with candidates (written atomically)")->required();
  return [f]() {
    const miso::nn::Model model = miso::nn::load_model(f->model);
    std::ifstream in(f->problems);
    MISO_CHECK(in.good(), "cannot open '", f->problems, "'");
    json doc;
    try {
      doc = json::parse(in);
    } catch (const std::exception& e) {
      throw miso::Error("'" + f->problems + "': malformed JSON (" + e.what() + ")");
    }
    MISO_CHECK(doc.is_object() && doc.contains("task") && doc.contains("problems") && doc["problems"].is_array(), "'", f->problems,
               "': expected {\"task\": T, \"problems\": [...]}");
    const std::string task = doc["task"].get<std::string>();
    MISO_CHECK(task == model.task, "the problems are for task '", task, "' but the model is for '", model.task, "'");
    const miso::TaskShape ts = miso::task_shape(model.task);
    const int B = static_cast<int>(doc["problems"].size()), H = ts.horizon, NX = ts.nx, NU = ts.nu, K = model.candidates();
    std::vector<float> x0(static_cast<size_t>(B) * NX), ref(static_cast<size_t>(B) * (H + 1) * NX, 0.f),
        wsu(static_cast<size_t>(B) * H * NU, 0.f), wsx(static_cast<size_t>(B) * (H + 1) * NX, 0.f);
    for (int b = 0; b < B; ++b) {
      const json& p = doc["problems"][b];
      const std::string at = "problems[" + std::to_string(b) + "]";
      MISO_CHECK(p.contains("state"), at, ": 'state' is missing");
      read_vec(p["state"], NX, at + ".state", &x0[static_cast<size_t>(b) * NX]);
      float* r = &ref[static_cast<size_t>(b) * (H + 1) * NX];
      if (p.contains("reference")) {
        read_rows(p["reference"], H + 1, NX, at + ".reference", r);
      } else {
        MISO_CHECK(p.contains("goal"), at, ": needs 'goal' or 'reference'");
        read_vec(p["goal"], NX, at + ".goal", r);
        for (int t = 1; t <= H; ++t) std::copy(r, r + NX, r + t * NX);
      }
      if (p.contains("warm_start")) {
        read_rows(p["warm_start"].at("controls"), H, NU, at + ".warm_start.controls", &wsu[static_cast<size_t>(b) * H * NU]);
        read_rows(p["warm_start"].at("states"), H + 1, NX, at + ".warm_start.states", &wsx[static_cast<size_t>(b) * (H + 1) * NX]);
      }
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<float> cand = miso::nn::predict_candidates(model, x0.data(), ref.data(), wsu.data(), wsx.data(), B);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    for (int b = 0; b < B; ++b) {
      json ks = json::array();
      for (int k = 0; k < K; ++k) {
        json seq = json::array();
        for (int t = 0; t < H; ++t) {
          json row = json::array();
          for (int d = 0; d < NU; ++d) row.push_back(cand[((static_cast<size_t>(b) * K + k) * H + t) * NU + d]);
          seq.push_back(row);
        }
        ks.push_back(seq);
      }
      doc["problems"][b]["candidates"] = ks;
    }
    const std::string text = doc.dump(1) + "\n";
    miso::io::write_file_atomic(f->out, std::vector<uint8_t>(text.begin(), text.end()));
    std::printf("predicted %d x %d candidates (%s, task %s) in %.2f ms; wrote %s\n", B, K,
                model.kind == miso::nn::ModelKind::Ensemble ? "ensemble" : "transformer", model.task.c_str(), ms, f->out.c_str());
    return 0;
  };
}

}  // namespace
