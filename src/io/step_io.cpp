#include "stealthcov/io/step_io.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/sim/control_step.hpp"

namespace stealthcov::io {
namespace {

[[noreturn]] void fail(const std::string& source, const std::string& key,
                       const std::string& problem, const nlohmann::json& value) {
  throw ConfigError(source + ": key '" + key + "' " + problem + " (value: " + value.dump() + ")");
}

Vector5 read_five(const nlohmann::json& value, const std::string& source, const std::string& key) {
  if (!value.is_array() || value.size() != 5) fail(source, key, "must be a list of 5 numbers", value);
  Vector5 result;
  for (int k = 0; k < 5; ++k) {
    if (!value[static_cast<std::size_t>(k)].is_number()) {
      fail(source, key, "must be a list of 5 numbers", value);
    }
    result[k] = value[static_cast<std::size_t>(k)].get<double>();
  }
  return result;
}

core::ImportanceField field_from_values(std::span<const double> values, std::int64_t num_cells,
                                        const std::string& source, const std::string& key,
                                        const nlohmann::json& shown) {
  if (static_cast<std::int64_t>(values.size()) != num_cells) {
    fail(source, key, "must hold m = " + std::to_string(num_cells) + " values, found " + std::to_string(values.size()),
         shown);
  }
  core::ImportanceField field;
  field.values.resize(values.size());
  for (std::size_t j = 0; j < values.size(); ++j) {
    if (!(values[j] >= 0.0 && values[j] <= 1.0)) {
      fail(source, key, "value " + std::to_string(j) + " is outside [0, 1]", shown);
    }
    field.values[j] = static_cast<float>(values[j]);
  }
  return field;
}

core::ImportanceField read_phi(const nlohmann::json& value, std::int64_t num_cells,
                               const std::string& source, const std::filesystem::path& base_dir) {
  if (value.is_number()) {
    const double phi = value.get<double>();
    if (!(phi >= 0.0 && phi <= 1.0)) fail(source, "phi", "must lie in [0, 1]", value);
    return core::ImportanceField(num_cells, phi);
  }
  if (!value.is_object() || !value.contains("file") || !value["file"].is_string() || value.size() != 1) {
    fail(source, "phi", "must be a number in [0, 1] or {\"file\": path}", value);
  }
  std::filesystem::path path = value["file"].get<std::string>();
  if (path.is_relative()) path = base_dir / path;
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) fail(source, "phi.file", "cannot be opened", value["file"]);
  const auto bytes = static_cast<std::int64_t>(in.tellg());
  if (bytes != num_cells * 8) {
    fail(source, "phi.file",
         "must hold m = " + std::to_string(num_cells) + " float64 values (" +
             std::to_string(num_cells * 8) + " bytes), found " + std::to_string(bytes) + " bytes",
         value["file"]);
  }
  in.seekg(0);
  std::vector<unsigned char> buffer(static_cast<std::size_t>(bytes));
  in.read(reinterpret_cast<char*>(buffer.data()), bytes);
  std::vector<double> values(static_cast<std::size_t>(num_cells));
  for (std::int64_t j = 0; j < num_cells; ++j) {
    std::uint64_t bits = 0;
    for (int b = 7; b >= 0; --b) bits = (bits << 8) | buffer[static_cast<std::size_t>(8 * j + b)];
    values[static_cast<std::size_t>(j)] = std::bit_cast<double>(bits);
  }
  return field_from_values(values, num_cells, source, "phi.file", value["file"]);
}

nlohmann::json vec_json(const Vector& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

}  // namespace

nlohmann::json evaluate_step(const nlohmann::json& request, const std::string& source,
                             const std::filesystem::path& base_dir, std::span<const double> phi_values) {
  if (!request.is_object()) fail(source, "(top level)", "must be an object", request);
  for (const auto& [key, value] : request.items()) {
    if (key != "drones" && key != "u_h" && key != "phi" && key != "config" && key != "virtual_drone") {
      fail(source, key, "is not a known key (known: drones, u_h, phi, config, virtual_drone)", value);
    }
  }
  if (!request.contains("drones") || !request["drones"].is_array() || request["drones"].empty()) {
    fail(source, "drones", "must be a non-empty list of [x, y, z, yaw, pitch]",
         request.value("drones", nlohmann::json()));
  }
  if (!request.contains("u_h")) fail(source, "u_h", "is required", nullptr);
  const Vector5 human_input = read_five(request["u_h"], source, "u_h");

  nlohmann::json config_json = request.value("config", nlohmann::json::object());
  if (!config_json.is_object()) fail(source, "config", "must be an object", config_json);
  if (config_json.contains("drones")) fail(source, "config.drones", "comes from the top-level 'drones'", config_json["drones"]);
  nlohmann::json drones = nlohmann::json::array();
  for (std::size_t i = 0; i < request["drones"].size(); ++i) {
    drones.push_back(vec_json(read_five(request["drones"][i], source, "drones[" + std::to_string(i) + "]")));
  }
  config_json["drones"] = {{"initial", drones}};
  const ScenarioConfig scenario = parse_scenario_json(config_json, source + " (config)", base_dir);
  const sim::SimulationConfig& sim = scenario.simulation;

  const core::CellGrid grid(sim.grid);
  if (!phi_values.empty() && request.contains("phi")) {
    fail(source, "phi", "is given twice (in the request and as values)", request["phi"]);
  }
  core::ImportanceField phi =
      phi_values.empty() ? read_phi(request.value("phi", nlohmann::json(sim.coverage.importance.initial)),
                                    grid.num_cells(), source, base_dir)
                         : field_from_values(phi_values, grid.num_cells(), source, "phi",
                                             "(" + std::to_string(phi_values.size()) + " values)");
  const core::Swarm swarm = core::Swarm::from_poses(sim.initial_poses);
  const core::AveragePose average = core::average_pose(swarm);
  core::VirtualDrone virtual_drone = core::VirtualDrone::from_average(average);
  if (request.contains("virtual_drone")) {
    const Vector5 pose = read_five(request["virtual_drone"], source, "virtual_drone");
    virtual_drone = {pose.head<3>(), pose[3], pose[4]};
  }

  // The decision of a step of `run` from this state (φ left as it is), per mode, each cold.
  sim::ControlStep control_step(grid, sim.coverage, sim.controller, sim.command_limits);
  const sim::HumanCommand command{0.0, human_input};
  nlohmann::json out;
  for (core::StealthMode mode : {core::StealthMode::Off, core::StealthMode::Paper, core::StealthMode::Exact}) {
    sim::ControlStepData step = control_step.create_data(swarm.size());
    control_step.compute(step, command.time, swarm, virtual_drone, command, phi, 0.0, mode);
    if (mode == core::StealthMode::Exact) {  // the state's figures, the same in every mode
      out["m"] = grid.num_cells();
      out["J"] = step.coverage.cost;
      out["Jdot"] = step.coverage.cost_rate;
      out["pbar"] = vec_json(average.position);
      out["obar"] = vec_json(average.axis);
      out["u_h"] = vec_json(step.human_command);
      out["drones"] = nlohmann::json::array();
      for (const core::DroneCoverage& drone : step.coverage.drones) {
        out["drones"].push_back({{"cells", drone.cells}, {"J", drone.cost}, {"b", drone.b},
                                 {"beta", vec_json(drone.beta)}, {"c", drone.c}});
      }
    }
    const core::ControlDecision& decision = step.decision();
    const Vector total = decision.total_input();
    nlohmann::json per_drone = nlohmann::json::array();
    for (Index i = 0; i < swarm.size(); ++i) per_drone.push_back(vec_json(total.segment<5>(5 * i)));
    const std::string name = to_string(mode);
    out["u"][name] = per_drone;
    out["status"][name] = {{"outcome", core::to_string(decision.outcome)},
                           {"qp_status", qp::to_string(decision.qp_status)},
                           {"qp_iterations", decision.qp_iterations},
                           {"kkt_residual", decision.kkt_residual},
                           {"stealth_relaxed", decision.outcome == core::ControlOutcome::StealthRelaxed},
                           {"fallback", decision.outcome == core::ControlOutcome::Fallback},
                           {"slacks", vec_json(decision.slacks)},
                           {"u_h_applied", vec_json(decision.applied_command)},
                           {"human_clipped", decision.human_clipped},
                           {"degenerate_axis", decision.degenerate_axis},
                           {"orientation_rank", decision.orientation_rank}};
  }
  return out;
}

}  // namespace stealthcov::io
