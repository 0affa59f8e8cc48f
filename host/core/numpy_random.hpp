// NumPy's legacy RandomState stream (MT19937 seeded by init_genrand, 53-bit doubles), so problem
// sampling draws exactly the reference's instances: np.random.seed(s); np.random.uniform(a, b).
#pragma once

#include <cstdint>
#include <random>

namespace miso::host {

class NumpyLegacyRandom {
 public:
  explicit NumpyLegacyRandom(std::uint32_t seed) : mt_(seed) {}
  //! random_sample(): (a >> 5, b >> 6) combined into a double in [0, 1).
  double random_sample() {
    const std::uint32_t a = static_cast<std::uint32_t>(mt_()) >> 5, b = static_cast<std::uint32_t>(mt_()) >> 6;
    return (a * 67108864.0 + b) / 9007199254740992.0;
  }
  double uniform(double low, double high) { return low + (high - low) * random_sample(); }

 private:
  std::mt19937 mt_;  // std::mt19937(seed) is MT19937's init_genrand, as NumPy's integer seeding
};

}  // namespace miso::host
