#pragma once
// `stealthcov step STATE.json`: one controller step evaluated from a JSON state, for checking
// the math from outside.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace stealthcov::io {

// request: {"drones": [[x,y,z,yaw,pitch],...], "u_h": [5], "phi": number | {"file": path},
// "config": {overrides, same keys as the YAML}}; the φ file holds m little-endian float64 values
// in cell index order, relative paths resolved against base_dir. Throws ConfigError naming
// `source`, the key and the value on bad input.
nlohmann::json evaluate_step(const nlohmann::json& request, const std::string& source,
                             const std::filesystem::path& base_dir);

}  // namespace stealthcov::io
