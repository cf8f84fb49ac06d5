// `stealthcov step` on an arbitrary JSON document. A clean rejection is io::ConfigError (or text
// that is not JSON); any other exception, a crash or a sanitizer report is a finding.
//
// Legal requests can be slow by design: the grid may hold up to 2e9 cells (config.cpp) and the
// number of drones is not limited, and one step costs O(m·n) plus a dense QP in 5n variables. So
// that a run makes progress, every request is evaluated on a grid of 300 cells (the grid keys
// are fuzzed by fuzz_config) and requests with more than 16 drones are skipped.
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

#include "stealthcov/io/config.hpp"
#include "stealthcov/io/step_io.hpp"

namespace {

constexpr std::size_t kMaxDrones = 16;

bool bound_work(nlohmann::json& request) {
  if (!request.is_object()) return true;
  if (const auto drones = request.find("drones"); drones != request.end() && drones->size() > kMaxDrones) {
    return false;
  }
  nlohmann::json& config = request["config"];
  if (config.is_null()) config = nlohmann::json::object();
  if (!config.is_object()) return true;
  nlohmann::json& grid = config["grid"];
  if (grid.is_null()) grid = nlohmann::json::object();
  if (!grid.is_object()) return true;
  grid["lo"] = {-1.0, -1.0, 0.4};
  grid["hi"] = {1.0, 1.0, 1.2};
  grid["cell_size"] = 0.4;
  grid["yaw_bins"] = 3;
  grid["pitch_bins"] = 2;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json request = nlohmann::json::parse(data, data + size, nullptr, /*allow_exceptions=*/false);
  if (request.is_discarded() || !bound_work(request)) return 0;
  try {
    stealthcov::io::evaluate_step(request, "fuzz.json", STEALTHCOV_CONFIG_DIR);
  } catch (const stealthcov::io::ConfigError&) {
  }
  return 0;
}
