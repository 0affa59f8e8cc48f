// Evaluation of initializers (spec/reference.md §8–§9, spec/port.md "Metrics"): every method turns a
// problem and its warm start into K candidates, the optimizer refines them (single or multiple
// mode), and the cost is J of the returned solution. One-off: instances replayed from warm-start
// closed-loop logs of test episodes, mean ± SE over instances. Sequential: each method drives its
// own closed loop, mean over steps, then mean ± SE over episodes.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "miso/options.hpp"
#include "miso/solve.hpp"

namespace miso {

enum class Setting { OneOff, Sequential };
Setting parse_setting(const std::string& s);  //!< "one-off" | "sequential"
std::string setting_name(Setting s);

//! Method names: the registered initializers (miso/initializer.hpp), built-ins first: warm-start,
//! warm-start-perturb, regression, regression-perturb, multi-output, ensemble, miso-pd, miso-wta,
//! miso-mix, miso-pd-star, miso-wta-star, miso-mix-star, oracle; then the program's own.
std::vector<std::string> method_names();

struct EvalOptions {
  std::string task = "cartpole";
  Setting setting = Setting::OneOff;
  Mode mode = Mode::Single;
  std::vector<std::string> methods;
  int K = 32;
  std::string models_dir;               //!< <dir>/<task>/<model>.safetensors (see model_path)
  int episodes = 20;
  std::uint64_t first_seed = 1000000;   //!< test episodes; training data uses seeds below this
  int steps = 0;                        //!< 0: default_episode_steps(task)
  std::string plant;                    //!< closed-loop plant (sequential episodes, and those one-off instances come from); empty: the task's
  double perturb_sigma = 0.01;          //!< the perturbation baselines' N(0, sigma^2)
  std::uint64_t seed = 0;               //!< perturbation noise and MPPI noise
  double violation_beta = -1;           //!< Λ: argmin J + beta * violation; < 0: the task's default
  SolverOptions online;                 //!< every method except oracle
  SolverOptions oracle;                 //!< the oracle proxy
  Backend backend = Backend::Cpu;        //!< where every method plans (miso/planner.hpp)
  bool progress = true;
};

struct EvalRow {
  std::string method;
  int K = 0;                            //!< candidates handed to the optimizer (MISO*: K + 1)
  double mean = 0, se = 0;
  int n = 0;                            //!< instances (one-off) or episodes (sequential)
  double share_not_worse_than_warm_start = 0;
  std::vector<double> argmin_frequency; //!< (K) share of instances where each candidate was selected
  std::vector<double> values;           //!< per instance (one-off) or per episode (sequential) costs
};

struct EvalReport {
  EvalOptions options;
  std::vector<EvalRow> rows;
  nlohmann::json to_json() const;
};

//! The file a method's model is read from: <dir>/<task>/<name>-K<K>.safetensors if present, else
//! <dir>/<task>/<name>.safetensors (name: regression, ensemble, multi-output, miso-pd, miso-wta, miso-mix).
std::string model_path(const std::string& dir, const std::string& task, const std::string& name, int K);

//! Runs every method (EvalOptions::methods, names of registered initializers). Throws miso::Error
//! on an unknown method (listing the registered ones) or a missing/mismatched model, and
//! if a MISO* method ever ends worse than the warm start on an instance (the guarantee is asserted).
EvalReport run_eval(const EvalOptions& options);

}  // namespace miso
