// --backend (backend_cli.hpp): the flag and the checks that make `--backend cuda` fail clearly.
#include "backend_cli.hpp"

#include "miso/error.hpp"

#if defined(MISO_HAS_CUDA)
#include "cuda/device_info.h"
#endif

namespace miso::tools {

void add_backend_flag(CLI::App& app, std::string& backend) {
  app.add_option("--backend", backend,
                 "cpu | cuda: where the optimizer, its rollouts and the selection run (cuda: the GPU solvers of "
                 "cuda/solvers/, results equal to the CPU's within cuda/README.md's tolerance)")
      ->capture_default_str();
}

Backend checked_backend(const std::string& name) {
  const Backend b = parse_backend(name);
  if (b != Backend::Cuda) return b;
#if defined(MISO_HAS_CUDA)
  MISO_CHECK(cuda::visible_device_count() > 0,
             "--backend cuda: no CUDA device is visible to this process (no GPU, no driver, or CUDA_VISIBLE_DEVICES "
             "hides them); use --backend cpu");
#else
  throw Error("--backend cuda: this miso was built without CUDA (configure with -DMISO_CUDA=ON where nvcc is "
              "installed); use --backend cpu");
#endif
  return b;
}

}  // namespace miso::tools
