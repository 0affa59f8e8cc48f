// Atomic file output: data goes to a temporary file beside the target, is flushed, then renamed
// over it, so a reader never sees a half-written file and an interrupted write loses nothing.
#pragma once

#include <string>
#include <string_view>

namespace miso {

//! Writes bytes to path atomically (through `path`.tmp.<pid>); throws miso::Error naming the path and
//! the failed step. First removes the temp files of earlier writers of path that were killed
//! (remove_orphan_temp_files).
void write_file_atomic(const std::string& path, std::string_view bytes);

//! Removes `path`.tmp.<pid> files whose process no longer exists (kill(pid, 0) fails with ESRCH):
//! what a writer killed between creating its temp file and renaming it left behind. A live process's
//! temp file is never touched. Returns how many were removed.
int remove_orphan_temp_files(const std::string& path);

//! Reads a whole file; throws miso::Error naming the path when it cannot be opened or read.
std::string read_file(const std::string& path);

}  // namespace miso
