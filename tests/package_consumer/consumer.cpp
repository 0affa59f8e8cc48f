// Uses the installed package the way an application would: sample a batch of cart-pole problems,
// propose candidates with a bundled model, solve them (multiple box-DDP, MISO* with the warm start
// as candidate 0), and check the result. Exit code 0 only if everything is finite and the
// warm-start guarantee holds. Usage: miso_consumer <path to cartpole/miso-wta.safetensors>
#include <cmath>
#include <cstdio>
#include <vector>

#include "miso/nn/model.hpp"
#include "miso/nn/predictor.hpp"
#include "miso/sampling.hpp"
#include "miso/solve.hpp"
#include "miso/task_registry.hpp"
#include "miso/warm_start.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <cartpole miso-wta model .safetensors>\n", argv[0]);
    return 2;
  }
  try {
    constexpr int B = 16;
    const miso::TaskShape sh = miso::task_shape("cartpole");
    const auto pb = miso::sample_problems<float>("cartpole", B, 1000000);
    std::vector<float> ws_u(static_cast<size_t>(B) * sh.horizon * sh.nu, 0.f),
        ws_x(static_cast<size_t>(B) * (sh.horizon + 1) * sh.nx, 0.f);
    const miso::nn::Model model = miso::nn::load_model(argv[1]);
    const int K = model.candidates();
    const std::vector<float> proposed =
        miso::nn::predict_candidates(model, pb.x0.data(), pb.reference.data(), ws_u.data(), ws_x.data(), B);
    const std::vector<float> cands = miso::with_warm_start_candidate(proposed, B, K, ws_u, sh.horizon, sh.nu);
    const auto opts = miso::online_preset("cartpole", miso::default_optimizer("cartpole"));
    const auto r = miso::solve<float>(pb, cands.data(), K + 1, opts, miso::Mode::Multiple);
    const auto ws = miso::solve<float>(pb, ws_u.data(), 1, opts, miso::Mode::Multiple);
    double miso_sum = 0, ws_sum = 0;
    for (int b = 0; b < B; ++b) {
      if (!std::isfinite(r.selected_cost(b)) || r.selected_cost(b) > ws.selected_cost(b)) {
        std::fprintf(stderr, "problem %d: MISO* %g vs warm start %g\n", b, r.selected_cost(b), ws.selected_cost(b));
        return 1;
      }
      miso_sum += r.selected_cost(b);
      ws_sum += ws.selected_cost(b);
    }
    std::printf("consumer: %d cart-pole problems, K = %d: MISO* mean cost %.4f, warm start %.4f\n", B, K + 1,
                miso_sum / B, ws_sum / B);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "consumer: error: %s\n", e.what());
    return 2;
  }
}
