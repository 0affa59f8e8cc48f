// One libFuzzer target (MISO_FUZZ=ON): MISO_FUZZ_TARGET names the entry of entries.cpp it drives.
#include <cstddef>
#include <cstdint>

#include "entries.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const miso::fuzz::Target& target = miso::fuzz::find_target(MISO_FUZZ_TARGET);
  miso::fuzz::run_one(target, data, size);
  return 0;
}
