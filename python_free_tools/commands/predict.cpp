// `miso predict`: problems JSON in, the model's K candidate control sequences per problem out (physical
// units), written as the same problems document with "candidates" filled in, so `miso solve` reads it.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "backend_cli.hpp"
#include "command_registry.hpp"
#include "host/io/safetensors.hpp"
#include "miso/error.hpp"
#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/problem_file.hpp"
#include "miso/task_registry.hpp"

#if defined(MISO_HAS_CUDA)
#include "cuda/planner/device_step.h"
#endif

namespace {

using nlohmann::json;

struct PredictFlags {
  std::string model, problems, out, backend = "cpu";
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
  miso::tools::add_backend_flag(sub, f->backend);
  return [f]() {
    const miso::Backend backend = miso::tools::checked_backend(f->backend);
    const miso::nn::Model model = miso::nn::load_model(f->model);  // weights finite, scalers fit the task
    // The problems are read as `miso solve` reads them: strict JSON, every field checked, numbers finite
    // and within float32 (1e308 became inf here and gave null candidates).
    const json doc = miso::read_json_file(f->problems);
    const miso::ProblemFile pf = miso::parse_problem_file(doc, f->problems);
    MISO_CHECK(pf.problems.task == model.task, "the problems are for task '", pf.problems.task, "' but the model is for '",
               model.task, "'");
    const miso::TaskShape ts = miso::task_shape(model.task);
    const int B = pf.problems.B, H = ts.horizon, NU = ts.nu, K = model.candidates();
    const std::vector<float> x0(pf.problems.x0.begin(), pf.problems.x0.end()),
        ref(pf.problems.reference.begin(), pf.problems.reference.end()), wsu(pf.ws_controls.begin(), pf.ws_controls.end()),
        wsx(pf.ws_states.begin(), pf.ws_states.end());
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<float> cand;
    if (backend == miso::Backend::Cpu) {
      cand = miso::nn::predict_candidates(model, x0.data(), ref.data(), wsu.data(), wsx.data(), B);
    } else {
#if defined(MISO_HAS_CUDA)  // checked_backend refuses cuda elsewhere
      cand = miso::cuda::predict_on_device(model, x0.data(), ref.data(), wsu.data(), wsx.data(), B);
#endif
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // Never a non-finite candidate in the output (JSON would hold null): the model's weights and scalers
    // and the problem's numbers are finite float32, so this problem overflows the network. Nothing is written.
    for (int b = 0; b < B; ++b)
      for (size_t i = 0; i < static_cast<size_t>(K) * H * NU; ++i) {
        const float v = cand[static_cast<size_t>(b) * K * H * NU + i];
        const int k = static_cast<int>(i / (static_cast<size_t>(H) * NU));
        MISO_CHECK(std::isfinite(v), "'", f->problems, "': problems[", b, "]: model '", f->model, "' gives a non-finite candidate (",
                   v, " in candidate ", k, "): this problem's values overflow the network in float32");
      }
    json out = doc;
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
      out["problems"][b]["candidates"] = ks;
    }
    const std::string text = out.dump(1) + "\n";
    miso::io::write_file_atomic(f->out, std::vector<uint8_t>(text.begin(), text.end()));
    std::printf("predicted %d x %d candidates (%s, task %s, %s) in %.2f ms; wrote %s\n", B, K,
                model.kind == miso::nn::ModelKind::Ensemble ? "ensemble" : "transformer", model.task.c_str(),
                backend == miso::Backend::Cuda ? "GPU" : "CPU", ms, f->out.c_str());
    return 0;
  };
}

}  // namespace
