#pragma once
// `stealthcov step STATE.json`: one controller step evaluated from a JSON state, for checking
// the math from outside.
#include <filesystem>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"

namespace stealthcov::io {

// request: {"drones": [[x,y,z,yaw,pitch],...], "u_h": [5], "phi": number | {"file": path},
// "virtual_drone": [x,y,z,yaw,pitch] (default: the drones' average pose), "config": {overrides,
// same keys as the YAML}}; the decision is that of a step of `run` from this state. The φ file holds m little-endian float64 values
// in cell index order, relative paths resolved against base_dir. Throws ConfigError naming
// `source`, the key and the value on bad input.
// phi_values: φ given as m values in cell index order instead of the request's "phi" (which must
// then be absent), e.g. from a NumPy array; each must lie in [0, 1].
nlohmann::json evaluate_step(const nlohmann::json& request, const std::string& source,
                             const std::filesystem::path& base_dir, std::span<const double> phi_values = {});

}  // namespace stealthcov::io
