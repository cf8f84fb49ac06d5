// The scenario parser on arbitrary YAML text. A clean rejection is io::ConfigError (or YAML that
// does not parse, which load_scenario turns into one); any other exception, a crash or a
// sanitizer report is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include <yaml-cpp/yaml.h>

#include "stealthcov/io/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    return 0;
  }
  try {
    stealthcov::io::parse_scenario(root, "fuzz.yaml", STEALTHCOV_CONFIG_DIR);
  } catch (const stealthcov::io::ConfigError&) {
  }
  return 0;
}
