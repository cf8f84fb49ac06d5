// YAML loader for SceneConfig. Every error names the file, the key path and the value.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

#include <yaml-cpp/yaml.h>

#include "stealthcov/recon/scene.hpp"

namespace stealthcov::recon {
namespace {

constexpr double kMaxCoordinate = 100.0;  // metres
constexpr double kMaxBoxSize = 50.0;      // metres
constexpr double kMaxYawDeg = 360.0;

std::string flow_text(const YAML::Node& node) {
  YAML::Emitter emitter;
  emitter.SetSeqFormat(YAML::Flow);
  emitter.SetMapFormat(YAML::Flow);
  emitter << node;
  return emitter.c_str();
}

class ConfigReader {
 public:
  explicit ConfigReader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& value, const std::string& why) const {
    throw std::runtime_error(file_ + ": key '" + key + "' = '" + value + "': " + why);
  }
  [[noreturn]] void fail(const std::string& key, const YAML::Node& node, const std::string& why) const {
    fail(key, flow_text(node), why);
  }

  void require_map(const YAML::Node& node, const std::string& key) const {
    if (!node.IsMap()) fail(key, node, "expected a mapping");
  }

  void check_keys(const YAML::Node& node, const std::string& key, std::initializer_list<const char*> allowed) const {
    require_map(node, key);
    for (const auto& entry : node) {
      const std::string name = entry.first.as<std::string>();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return name == a; })) {
        std::string expected;
        for (const char* a : allowed) expected += std::string(expected.empty() ? "" : ", ") + a;
        fail(join(key, name), entry.second, "unknown key (expected one of: " + expected + ")");
      }
    }
  }

  YAML::Node child(const YAML::Node& node, const std::string& key, const char* name) const {
    const YAML::Node value = node[name];
    if (!value) throw std::runtime_error(file_ + ": missing key '" + join(key, name) + "'");
    return value;
  }

  double number(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar()) fail(key, node, "expected a number");
    double value = 0.0;
    if (!YAML::convert<double>::decode(node, value) || !std::isfinite(value)) fail(key, node, "expected a finite number");
    return value;
  }

  double number_in(const YAML::Node& node, const std::string& key, double lo, double hi, const char* what) const {
    const double value = number(node, key);
    if (value < lo || value > hi) fail(key, node, std::string("out of range: ") + what);
    return value;
  }

  bool boolean(const YAML::Node& node, const std::string& key) const {
    bool value = false;
    if (!node.IsScalar() || !YAML::convert<bool>::decode(node, value)) fail(key, node, "expected true or false");
    return value;
  }

  std::string text(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar()) fail(key, node, "expected a string");
    return node.Scalar();
  }

  Eigen::VectorXd numbers(const YAML::Node& node, const std::string& key, int n) const {
    if (!node.IsSequence() || static_cast<int>(node.size()) != n) {
      fail(key, node, "expected a list of " + std::to_string(n) + " numbers");
    }
    Eigen::VectorXd v(n);
    for (int i = 0; i < n; ++i) v[i] = number(node[i], key + "[" + std::to_string(i) + "]");
    return v;
  }

  static std::string join(const std::string& key, const std::string& name) { return key.empty() ? name : key + "." + name; }

 private:
  std::string file_;
};

TextureKind texture_kind(const ConfigReader& reader, const YAML::Node& node, const std::string& key) {
  const std::string name = reader.text(node, key);
  if (name == "flat") return TextureKind::flat;
  if (name == "plaster") return TextureKind::plaster;
  if (name == "wood") return TextureKind::wood;
  if (name == "tiles") return TextureKind::tiles;
  if (name == "fabric") return TextureKind::fabric;
  reader.fail(key, node, "unknown texture (expected flat, plaster, wood, tiles or fabric)");
}

Eigen::Vector3f color(const ConfigReader& reader, const YAML::Node& node, const std::string& key) {
  const Eigen::VectorXd c = reader.numbers(node, key, 3);
  if (c.minCoeff() < 0.0 || c.maxCoeff() > 1.0) reader.fail(key, node, "out of range: colour components lie in [0, 1]");
  return c.cast<float>();
}

Material read_material(const ConfigReader& reader, const YAML::Node& name_node, const YAML::Node& node,
                       const std::string& key) {
  reader.check_keys(node, key, {"texture", "color", "color2", "scale"});
  Material m;
  m.name = reader.text(name_node, key);
  m.texture = texture_kind(reader, reader.child(node, key, "texture"), key + ".texture");
  m.color = color(reader, reader.child(node, key, "color"), key + ".color");
  if (node["color2"]) m.color2 = color(reader, node["color2"], key + ".color2");
  if (node["scale"]) {
    m.scale = static_cast<float>(reader.number_in(node["scale"], key + ".scale", 1e-3, 10.0, "scale lies in [0.001, 10] m"));
  }
  return m;
}

double yaw_rad(const ConfigReader& reader, const YAML::Node& node, const std::string& key) {
  if (!node["yaw_deg"]) return 0.0;
  const double deg = reader.number_in(node["yaw_deg"], key + ".yaw_deg", -kMaxYawDeg, kMaxYawDeg, "yaw_deg lies in [-360, 360]");
  return deg * std::numbers::pi / 180.0;
}

Eigen::Vector3d position(const ConfigReader& reader, const YAML::Node& node, const std::string& key) {
  const Eigen::Vector3d p = reader.numbers(node, key, 3);
  if (p.cwiseAbs().maxCoeff() > kMaxCoordinate) reader.fail(key, node, "out of range: coordinates lie in [-100, 100] m");
  return p;
}

SceneBox read_box(const ConfigReader& reader, const YAML::Node& node, const std::string& key,
                  const std::set<std::string>& materials) {
  reader.check_keys(node, key, {"centre", "size", "yaw_deg", "material"});
  SceneBox box;
  box.centre = position(reader, reader.child(node, key, "centre"), key + ".centre");
  const YAML::Node size = reader.child(node, key, "size");
  box.size = reader.numbers(size, key + ".size", 3);
  if (box.size.minCoeff() <= 0.0 || box.size.maxCoeff() > kMaxBoxSize) {
    reader.fail(key + ".size", size, "out of range: box sizes lie in (0, 50] m");
  }
  box.yaw = yaw_rad(reader, node, key);
  const YAML::Node material = reader.child(node, key, "material");
  box.material = reader.text(material, key + ".material");
  if (!materials.contains(box.material)) reader.fail(key + ".material", material, "no such material under 'materials'");
  return box;
}

std::string point_text(const Eigen::Vector3d& p) {
  char text[96];
  std::snprintf(text, sizeof text, "[%.3f, %.3f, %.3f]", p.x(), p.y(), p.z());
  return text;
}

// Furniture must stay inside the footprint and below the height limit.
void check_furniture_box(const ConfigReader& reader, const SceneConfig& config, const SceneObjectConfig& object,
                         const SceneBox& box, const YAML::Node& node, const std::string& key) {
  const Eigen::Isometry3d pose = world_from_box(object, box);
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner =
        pose * (0.5 * box.size).cwiseProduct(Eigen::Vector3d((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
    const bool inside = (corner.head<2>().array() >= config.furniture_min.array() - 1e-9).all() &&
                        (corner.head<2>().array() <= config.furniture_max.array() + 1e-9).all();
    if (!inside) {
      reader.fail(key, node, "furniture reaches outside furniture_footprint (world corner " + point_text(corner) + ")");
    }
    if (corner.z() >= config.max_furniture_top) {
      reader.fail(key, node, "furniture reaches max_furniture_top (world corner " + point_text(corner) + ")");
    }
  }
}

SceneObjectConfig read_object(const ConfigReader& reader, const YAML::Node& node, const std::string& key,
                              const std::set<std::string>& materials) {
  reader.check_keys(node, key, {"name", "kind", "origin", "yaw_deg", "scored", "boxes"});
  SceneObjectConfig object;
  const YAML::Node name = reader.child(node, key, "name");
  object.name = reader.text(name, key + ".name");
  if (object.name.empty()) reader.fail(key + ".name", name, "object names must not be empty");
  const YAML::Node kind = reader.child(node, key, "kind");
  const std::string kind_name = reader.text(kind, key + ".kind");
  if (kind_name == "structure") {
    object.kind = ObjectKind::structure;
  } else if (kind_name == "furniture") {
    object.kind = ObjectKind::furniture;
  } else {
    reader.fail(key + ".kind", kind, "expected structure or furniture");
  }
  if (node["origin"]) object.origin = position(reader, node["origin"], key + ".origin");
  object.yaw = yaw_rad(reader, node, key);
  if (node["scored"]) object.scored = reader.boolean(node["scored"], key + ".scored");
  const YAML::Node boxes = reader.child(node, key, "boxes");
  if (!boxes.IsSequence() || boxes.size() == 0) reader.fail(key + ".boxes", boxes, "expected a non-empty list of boxes");
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    object.boxes.push_back(read_box(reader, boxes[i], key + ".boxes[" + std::to_string(i) + "]", materials));
  }
  return object;
}

RegionConfig read_region(const ConfigReader& reader, const YAML::Node& node, const std::string& key,
                         const std::set<std::string>& objects) {
  reader.check_keys(node, key, {"name", "object", "margin", "z"});
  RegionConfig region;
  const YAML::Node name = reader.child(node, key, "name");
  region.name = reader.text(name, key + ".name");
  if (region.name.empty()) reader.fail(key + ".name", name, "region names must not be empty");
  const YAML::Node object = reader.child(node, key, "object");
  region.object = reader.text(object, key + ".object");
  if (!objects.contains(region.object)) reader.fail(key + ".object", object, "no such object under 'objects'");
  region.margin = reader.number_in(reader.child(node, key, "margin"), key + ".margin", 0.0, 10.0, "margin lies in [0, 10] m");
  const YAML::Node z = reader.child(node, key, "z");
  const Eigen::VectorXd heights = reader.numbers(z, key + ".z", 2);
  if (std::abs(heights.maxCoeff()) > kMaxCoordinate || std::abs(heights.minCoeff()) > kMaxCoordinate) {
    reader.fail(key + ".z", z, "out of range: heights lie in [-100, 100] m");
  }
  if (!(heights[1] > heights[0])) reader.fail(key + ".z", z, "expected [z_min, z_max] with z_max > z_min");
  region.z_min = heights[0];
  region.z_max = heights[1];
  return region;
}

SceneConfig parse(const ConfigReader& reader, const YAML::Node& root) {
  reader.check_keys(root, "", {"furniture_footprint", "max_furniture_top", "materials", "objects", "regions"});
  SceneConfig config;

  const YAML::Node footprint = reader.child(root, "", "furniture_footprint");
  reader.check_keys(footprint, "furniture_footprint", {"min", "max"});
  config.furniture_min = reader.numbers(reader.child(footprint, "furniture_footprint", "min"), "furniture_footprint.min", 2);
  config.furniture_max = reader.numbers(reader.child(footprint, "furniture_footprint", "max"), "furniture_footprint.max", 2);
  if ((config.furniture_max.array() <= config.furniture_min.array()).any()) {
    reader.fail("furniture_footprint", footprint, "max must exceed min in x and y");
  }
  config.max_furniture_top =
      reader.number_in(reader.child(root, "", "max_furniture_top"), "max_furniture_top", 0.0, 10.0, "lies in [0, 10] m");

  const YAML::Node materials = reader.child(root, "", "materials");
  reader.require_map(materials, "materials");
  std::set<std::string> material_names;
  for (const auto& entry : materials) {
    const std::string key = "materials." + entry.first.as<std::string>();
    config.materials.push_back(read_material(reader, entry.first, entry.second, key));
    material_names.insert(config.materials.back().name);
  }

  const YAML::Node objects = reader.child(root, "", "objects");
  if (!objects.IsSequence()) reader.fail("objects", objects, "expected a list of objects");
  std::set<std::string> object_names;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string key = "objects[" + std::to_string(i) + "]";
    SceneObjectConfig object = read_object(reader, objects[i], key, material_names);
    if (!object_names.insert(object.name).second) reader.fail(key + ".name", object.name, "duplicate object name");
    if (object.kind == ObjectKind::furniture) {
      for (std::size_t b = 0; b < object.boxes.size(); ++b) {
        check_furniture_box(reader, config, object, object.boxes[b], objects[i]["boxes"][b],
                            key + ".boxes[" + std::to_string(b) + "]");
      }
    }
    config.objects.push_back(std::move(object));
  }

  if (const YAML::Node regions = root["regions"]) {
    if (!regions.IsSequence()) reader.fail("regions", regions, "expected a list of regions");
    std::set<std::string> region_names;
    for (std::size_t i = 0; i < regions.size(); ++i) {
      const std::string key = "regions[" + std::to_string(i) + "]";
      RegionConfig region = read_region(reader, regions[i], key, object_names);
      if (!region_names.insert(region.name).second) reader.fail(key + ".name", region.name, "duplicate region name");
      config.regions.push_back(std::move(region));
    }
  }
  return config;
}

}  // namespace

SceneConfig load_scene_config(const std::filesystem::path& path) {
  const ConfigReader reader(path.string());
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path.string() + ": cannot open the scene file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path.string() + ": YAML syntax error: " + e.what());
  }
  try {
    return parse(reader, root);
  } catch (const YAML::Exception& e) {  // e.g. a mapping used as a key
    throw std::runtime_error(path.string() + ": unexpected YAML structure: " + e.what());
  }
}

}  // namespace stealthcov::recon
