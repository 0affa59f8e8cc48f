#include "bundled_models.hpp"

#include <filesystem>
#include <system_error>

namespace miso::tools {

std::string bundled_models_dir() {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path() / ".." / "share" / "miso" / "models";
    if (fs::is_directory(installed, ec)) return fs::weakly_canonical(installed, ec).string();
  }
  return MISO_BUNDLED_MODELS_DIR;
}

}  // namespace miso::tools
