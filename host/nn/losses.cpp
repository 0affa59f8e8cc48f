// miso_loss by task name (losses.hpp): the registered task's instantiation of miso_loss_task.
#include "miso/nn/losses.hpp"

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso::nn {

template <class S>
LossTerms miso_loss(const std::string& task, LossKind kind, const LossWeights& w, const S* u, const S* u_star, const S* x_star,
                    int B, int K, S* du) {
  return find_task(task).template loss<S>()(kind, w, u, u_star, x_star, B, K, du);
}

template LossTerms miso_loss<float>(const std::string&, LossKind, const LossWeights&, const float*, const float*, const float*, int,
                                    int, float*);
template LossTerms miso_loss<double>(const std::string&, LossKind, const LossWeights&, const double*, const double*, const double*,
                                     int, int, double*);

}  // namespace miso::nn
