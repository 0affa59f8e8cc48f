// Access to ../shared/fixtures (made by the reference implementations; see its README).
#pragma once

#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace miso::test {

inline std::string fixture_path(const std::string& name) { return std::string(MISO_FIXTURES_DIR) + "/" + name; }

inline nlohmann::json load_fixture_json(const std::string& name) {
  std::ifstream in(fixture_path(name));
  if (!in) throw std::runtime_error("cannot open fixture " + fixture_path(name) + " (configure with -DMISO_FIXTURES_DIR=<path to shared/fixtures>)");
  return nlohmann::json::parse(in);
}

}  // namespace miso::test
