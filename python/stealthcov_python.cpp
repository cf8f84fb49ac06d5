// The Python module `stealthcov`: one controller step (the `step` command) and a scenario run step by
// step, with NumPy arrays in and out. Config dicts take the YAML keys; bad keys raise ValueError
// naming the key, as the command line does.
#include <filesystem>
#include <memory>
#include <string>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/io/config.hpp"
#include "stealthcov/run/mission.hpp"
#include "stealthcov/io/step_io.hpp"

namespace py = pybind11;
using namespace stealthcov;

namespace {

nlohmann::json to_json(const py::handle& object) {
  if (object.is_none()) return nlohmann::json::object();
  const py::module_ json = py::module_::import("json");
  // NumPy scalars and arrays in a config dict are turned into plain numbers and lists first.
  const py::object plain = py::module_::import("numpy").attr("asarray");
  const py::object dumped = json.attr("dumps")(object, py::arg("default") = py::cpp_function([plain](py::handle value) {
                                                 return plain(value).attr("tolist")();
                                               }));
  return nlohmann::json::parse(dumped.cast<std::string>());
}

// JSON to Python, with every list of numbers (or of equal-length lists of numbers) as a float64 array.
py::object to_python(const nlohmann::json& value) {
  const auto numeric_row = [](const nlohmann::json& row) {
    return row.is_array() && !row.empty() &&
           std::all_of(row.begin(), row.end(), [](const nlohmann::json& x) { return x.is_number(); });
  };
  if (value.is_object()) {
    py::dict dict;
    for (const auto& [key, item] : value.items()) dict[py::str(key)] = to_python(item);
    return dict;
  }
  if (value.is_array()) {
    if (numeric_row(value)) return py::array_t<double>(py::cast(value.get<std::vector<double>>()));
    const bool matrix = !value.empty() && std::all_of(value.begin(), value.end(), [&](const nlohmann::json& row) {
      return numeric_row(row) && row.size() == value[0].size();
    });
    if (matrix) return py::array_t<double>(py::cast(value.get<std::vector<std::vector<double>>>()));
    py::list list;
    for (const auto& item : value) list.append(to_python(item));
    return list;
  }
  if (value.is_boolean()) return py::bool_(value.get<bool>());
  if (value.is_number_integer()) return py::int_(value.get<long long>());
  if (value.is_number()) return py::float_(value.get<double>());
  if (value.is_string()) return py::str(value.get<std::string>());
  return py::none();
}

py::object step(const py::array_t<double, py::array::c_style | py::array::forcecast>& drones,
                const py::array_t<double, py::array::c_style | py::array::forcecast>& u_h, const py::object& phi,
                const py::object& config) {
  if (drones.ndim() != 2 || drones.shape(1) != 5) throw py::value_error("drones must be an (n, 5) array");
  if (u_h.ndim() != 1 || u_h.shape(0) != 5) throw py::value_error("u_h must be a (5,) array");
  nlohmann::json request;
  request["drones"] = nlohmann::json::array();
  for (py::ssize_t i = 0; i < drones.shape(0); ++i) {
    request["drones"].push_back(std::vector<double>(drones.data(i, 0), drones.data(i, 0) + 5));
  }
  request["u_h"] = std::vector<double>(u_h.data(), u_h.data() + 5);
  request["config"] = to_json(config);
  py::array_t<double, py::array::c_style | py::array::forcecast> phi_values;
  if (py::isinstance<py::float_>(phi) || py::isinstance<py::int_>(phi)) {
    request["phi"] = phi.cast<double>();
  } else {
    phi_values = phi.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
    if (phi_values.ndim() != 1) throw py::value_error("phi must be a number or an (m,) array");
  }
  const nlohmann::json out = io::evaluate_step(
      request, "stealthcov.step", std::filesystem::current_path(),
      std::span<const double>(phi_values ? phi_values.data() : nullptr, phi_values ? phi_values.size() : 0));
  return to_python(out);
}

// A scenario run step by step: run::Mission, the loop `stealthcov run` uses.
class PySimulation {
 public:
  PySimulation(const py::object& config, const std::string& mode) {
    io::ScenarioConfig scenario =
        io::parse_scenario_json(to_json(config), "stealthcov.Simulation", std::filesystem::current_path());
    const core::StealthMode chosen = mode.empty() ? scenario.variants.front() : parse_mode(mode);
    mission_ = std::make_unique<run::Mission>(scenario, chosen);
  }

  // Steps `count` times; returns the record of the last step.
  py::dict step(int count) {
    if (count < 1) throw py::value_error("count must be at least 1");
    const sim::StepRecord* record = nullptr;
    for (int k = 0; k < count; ++k) record = &mission_->step();
    return record_dict(*record);
  }

  double time() const { return mission_->time(); }
  bool finished() const { return mission_->finished(); }
  long total_steps() const { return mission_->total_steps(); }

  // Views of the simulation's own memory (no copy), read-only, current until the next step.
  py::array state(const py::object& self) const {
    const Vector& g = mission_->simulation().swarm().state();
    return read_only(py::array_t<double>({g.size() / 5, Index{5}}, {5 * sizeof(double), sizeof(double)}, g.data(), self));
  }
  py::array phi(const py::object& self) const {
    const std::vector<float>& values = mission_->simulation().importance().values;
    return read_only(py::array_t<float>({static_cast<py::ssize_t>(values.size())}, {sizeof(float)}, values.data(), self));
  }
  double cost() const { return mission_->simulation().importance().mean(); }

 private:
  static core::StealthMode parse_mode(const std::string& mode) {
    for (core::StealthMode m : {core::StealthMode::Off, core::StealthMode::Paper, core::StealthMode::Exact}) {
      if (mode == io::to_string(m)) return m;
    }
    throw py::value_error("mode must be off, paper or exact (got '" + mode + "')");
  }
  static py::array read_only(py::array array) {
    array.attr("setflags")(py::arg("write") = false);
    return array;
  }
  static py::array_t<double> copy(const Vector& v) { return py::array_t<double>(v.size(), v.data()); }

  static py::dict record_dict(const sim::StepRecord& r) {
    py::dict d;
    d["t"] = r.time;
    d["J"] = r.cost;
    d["Jdot"] = r.cost_rate;
    d["state"] = copy(r.state).attr("reshape")(-1, 5);
    d["pbar"] = copy(r.average.position);
    d["obar"] = copy(r.average.axis);
    d["pv"] = copy(r.virtual_drone.position);
    d["ov"] = copy(r.virtual_drone.axis());
    d["pos_dev"] = r.position_deviation;
    d["axis_dev"] = r.axis_deviation;
    d["axis_drift"] = r.axis_drift;
    d["u_h"] = copy(r.human_command);
    d["u_h_applied"] = copy(r.u_h_applied);
    d["u_a"] = copy(r.decision.autonomous_input).attr("reshape")(-1, 5);
    d["u"] = copy(r.decision.total_input()).attr("reshape")(-1, 5);
    d["slacks"] = copy(r.decision.slacks);
    d["outcome"] = core::to_string(r.decision.outcome);
    d["qp_status"] = qp::to_string(r.decision.qp_status);
    d["qp_iterations"] = r.decision.qp_iterations;
    d["kkt_residual"] = r.decision.kkt_residual;
    d["deadman"] = r.deadman;
    d["command_saturated"] = r.command_saturated;
    d["human_clipped"] = r.decision.human_clipped;
    d["degenerate_axis"] = r.decision.degenerate_axis;
    d["axis_reseat"] = r.axis_reseat;
    d["orientation_rank"] = r.decision.orientation_rank;
    return d;
  }

  std::unique_ptr<run::Mission> mission_;
};

}  // namespace

PYBIND11_MODULE(stealthcov, m) {
  m.doc() = "Stealthy coverage control (Terunuma et al., arXiv 2602.00466): one controller step and scenario runs";
  py::register_exception<io::ConfigError>(m, "ConfigError", PyExc_ValueError);

  m.def("step", &step, py::arg("drones"), py::arg("u_h"), py::arg("phi") = 1.0, py::arg("config") = py::none(),
        "One controller step from a state, as `stealthcov step`: drones an (n, 5) array of [x, y, z, yaw, pitch], "
        "u_h the operator's (5,) command, phi a number or an (m,) float64 array in SPEC section 2 order, config a "
        "dict of the YAML keys. Returns the step command's JSON output as a dict, lists of numbers as arrays.");

  py::class_<PySimulation>(m, "Simulation",
                           "A scenario run step by step from a config dict (the YAML keys; drones.initial required).")
      .def(py::init<const py::object&, const std::string&>(), py::arg("config"), py::arg("mode") = "",
           "mode: off, paper or exact; default the first of scenario.variants")
      .def("step", &PySimulation::step, py::arg("count") = 1,
           "Advance `count` control steps; returns the record of the last (the state at its start, the inputs after it)")
      .def_property_readonly("time", &PySimulation::time)
      .def_property_readonly("finished", &PySimulation::finished)
      .def_property_readonly("total_steps", &PySimulation::total_steps)
      .def_property_readonly("J", &PySimulation::cost, "J of the current φ")
      .def_property_readonly(
          "state", [](const py::object& self) { return self.cast<const PySimulation&>().state(self); },
          "(n, 5) read-only view of the drones' current state G")
      .def_property_readonly(
          "phi", [](const py::object& self) { return self.cast<const PySimulation&>().phi(self); },
          "(m,) read-only float32 view of φ");
}
