// What every GPU test file shares: the skip where no device is visible, and a fresh seed per run
// (printed by the caller's SCOPED_TRACE, so a failure can be replayed).
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <random>

#include "cuda/device_info.h"

//! GTEST_SKIP() the calling test when this process sees no CUDA device.
#define MISO_REQUIRE_GPU() \
  if (::miso::cuda::visible_device_count() == 0) GTEST_SKIP() << "no CUDA device visible"

namespace miso::test {

//! A seed no earlier run used (std::random_device), for tests on fresh random inputs.
inline std::uint64_t fresh_seed() {
  static std::random_device rd;
  return (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
}

}  // namespace miso::test
