// The illustrative example; see toy.hpp.
#include "host/nn/toy.hpp"

#include <cmath>

#include "host/nn/trainer.hpp"
#include "kernels/tasks/toy.hpp"
#include "miso/error.hpp"
#include "miso/nn/predictor.hpp"

namespace miso::nn {

io::Dataset toy_dataset() {
  io::Dataset d = io::make_dataset("toy", 2);
  const float u[2][5] = {{-1, -0.5f, 0, 0, 0}, {1, 1, 0, 0, 0}};
  ToyTask::Params p;
  for (int i = 0; i < 2; ++i) {
    float x = 0;
    d.state_trajectory[i * 6] = x;
    for (int t = 0; t < 5; ++t) {
      d.input_trajectory[i * 5 + t] = u[i][t];
      float xn;
      ToyTask::step(p, &x, &u[i][t], &xn, static_cast<float*>(nullptr));
      x = xn;
      d.state_trajectory[i * 6 + t + 1] = x;
    }
  }
  return d;
}

ToyRun train_toy(const std::string& variant, uint64_t seed, int epochs) {
  TrainOptions o;
  o.task = "toy";
  if (variant == "ensemble") {
    o.kind = ModelKind::Ensemble;
    o.members = 2;
    o.loss = LossKind::None;
    o.config = default_config("toy", 1);
  } else {
    o.loss = parse_loss_kind(variant);
    MISO_CHECK(o.loss != LossKind::None, "toy: variant '", variant, "' (expected ensemble, pd, wta or mix)");
    o.config = default_config("toy", 2);
  }
  o.weights = default_loss_weights("toy", o.loss);
  o.epochs = epochs;
  o.batch = 2;
  o.lr = 3e-4;
  o.weight_decay = 0.01;
  o.clip = INFINITY;
  o.seed = seed;
  o.val_fraction = 0;
  o.standardize = false;
  const io::Dataset d = toy_dataset();
  TrainResult r = train_model(d, o);
  ToyRun run;
  run.variant = variant;
  run.seed = seed;
  run.model = std::move(r.best);
  const float x0 = 0, ref[6] = {0, 0, 0, 0, 0, 0}, wsu[5] = {0, 0, 0, 0, 0}, wsx[6] = {0, 0, 0, 0, 0, 0};
  run.controls = predict_candidates(run.model, &x0, ref, wsu, wsx, 1);
  const int K = run.model.candidates();
  ToyTask::Params p;
  for (int k = 0; k < K; ++k) {
    double x = 0;
    for (int t = 0; t < 5; ++t) {
      const double u = run.controls[k * 5 + t];
      double xn;
      ToyTask::step(p, &x, &u, &xn, static_cast<double*>(nullptr));
      x = xn;
    }
    run.final_states.push_back(x);
  }
  return run;
}

}  // namespace miso::nn
