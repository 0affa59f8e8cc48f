// Atomic file output: data goes to a temporary file beside the target, is flushed, then renamed
// over it, so a reader never sees a half-written file and an interrupted write loses nothing.
#pragma once

#include <string>
#include <string_view>

namespace miso {

//! Writes bytes to path atomically; throws miso::Error naming the path and the failed step.
void write_file_atomic(const std::string& path, std::string_view bytes);

//! Reads a whole file; throws miso::Error naming the path when it cannot be opened or read.
std::string read_file(const std::string& path);

}  // namespace miso
