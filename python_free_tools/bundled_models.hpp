// Where the bundled models are: <dir of the running executable>/../share/miso/models when miso is
// installed (cmake --install), else the source tree's python_free_tools/models.
#pragma once

#include <string>

namespace miso::tools {
std::string bundled_models_dir();
}  // namespace miso::tools
