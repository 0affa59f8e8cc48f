// Warm starts (miso/warm_start.hpp): the registered task's shift (miso/register_task.hpp: shift by
// one step and zero-pad; tasks with resimulate_warm_start, e.g. driving, roll out from x0).
#include "miso/warm_start.hpp"

#include <algorithm>

#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

template <class S>
void shift_warm_start(const std::string& task, const S* prev_u, const S* prev_x, const S* x0, S* ws_u, S* ws_x) {
  find_task(task).template warm_start<S>()(prev_u, prev_x, x0, ws_u, ws_x);
}

template <class S>
void zero_warm_start(const std::string& task, S* ws_u, S* ws_x) {
  const TaskShape sh = task_shape(task);
  std::fill(ws_u, ws_u + sh.horizon * sh.nu, S(0));
  std::fill(ws_x, ws_x + (sh.horizon + 1) * sh.nx, S(0));
}

template <class S>
std::vector<S> with_warm_start_candidate(const std::vector<S>& cands, int B, int K, const std::vector<S>& ws, int H, int nu) {
  const size_t per = static_cast<size_t>(H) * nu;
  MISO_CHECK(cands.size() == static_cast<size_t>(B) * K * per, "with_warm_start_candidate: candidates have ",
             cands.size(), " values, expected B*K*H*NU = ", B * K * per);
  MISO_CHECK(ws.size() == static_cast<size_t>(B) * per, "with_warm_start_candidate: warm starts have ", ws.size(),
             " values, expected B*H*NU = ", B * per);
  std::vector<S> out(static_cast<size_t>(B) * (K + 1) * per);
  for (int b = 0; b < B; ++b) {
    std::copy(ws.begin() + b * per, ws.begin() + (b + 1) * per, out.begin() + b * (K + 1) * per);
    std::copy(cands.begin() + b * K * per, cands.begin() + (b + 1) * K * per, out.begin() + (b * (K + 1) + 1) * per);
  }
  return out;
}

#define MISO_INSTANTIATE_WS(S)                                                                         \
  template void shift_warm_start<S>(const std::string&, const S*, const S*, const S*, S*, S*);        \
  template void zero_warm_start<S>(const std::string&, S*, S*);                                       \
  template std::vector<S> with_warm_start_candidate<S>(const std::vector<S>&, int, int, const std::vector<S>&, int, int);
MISO_INSTANTIATE_WS(float)
MISO_INSTANTIATE_WS(double)
#undef MISO_INSTANTIATE_WS

}  // namespace miso
