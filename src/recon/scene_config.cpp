// YAML loader for SceneConfig, on the one configuration reader (io/config_reader.hpp): every
// error names the file, the key path and the value.
#include <cstdio>
#include <numbers>
#include <optional>
#include <set>
#include <string>
#include <utility>

#include "stealthcov/io/config_reader.hpp"
#include "stealthcov/recon/scene.hpp"

namespace stealthcov::recon {
namespace {

using io::ConfigSection;
using io::kRequired;
using io::Range;

constexpr double kMaxCoordinate = 100.0;  // metres
constexpr double kMaxBoxSize = 50.0;      // metres
constexpr Range kCoordinate{-kMaxCoordinate, kMaxCoordinate};
constexpr Range kYawDeg{-360.0, 360.0};
constexpr double kDegree = std::numbers::pi / 180.0;

const io::Names<TextureKind> kTextures{{"flat", TextureKind::flat},
                                       {"plaster", TextureKind::plaster},
                                       {"wood", TextureKind::wood},
                                       {"tiles", TextureKind::tiles},
                                       {"fabric", TextureKind::fabric}};
const io::Names<ObjectKind> kObjectKinds{{"structure", ObjectKind::structure}, {"furniture", ObjectKind::furniture}};

Eigen::Vector3f color(ConfigSection& section, const std::string& key, const std::optional<Eigen::Vector3f>& fallback) {
  const std::optional<Eigen::VectorXd> fallback_d =
      fallback ? std::optional<Eigen::VectorXd>(fallback->cast<double>()) : std::nullopt;
  return section.numbers(key, 3, fallback_d, Range{0.0, 1.0}).cast<float>();
}

Material read_material(const std::string& name, ConfigSection& section) {
  section.allow_only({"texture", "color", "color2", "scale"});
  Material m;
  m.name = name;
  m.texture = section.choice<TextureKind>("texture", kRequired, kTextures);
  m.color = color(section, "color", kRequired);
  m.color2 = color(section, "color2", m.color2);
  m.scale = static_cast<float>(section.number("scale", m.scale, Range{1e-3, 10.0}));
  return m;
}

SceneBox read_box(ConfigSection& section, const std::set<std::string>& materials) {
  section.allow_only({"centre", "size", "yaw_deg", "material"});
  SceneBox box;
  box.centre = section.numbers("centre", 3, kRequired, kCoordinate);
  box.size = section.numbers("size", 3, kRequired, Range{0.0, kMaxBoxSize, true, false});
  box.yaw = section.number("yaw_deg", 0.0, kYawDeg) * kDegree;
  box.material = section.text("material", kRequired);
  if (!materials.contains(box.material)) section.fail("material", "names no material under 'materials'");
  return box;
}

std::string point_text(const Eigen::Vector3d& p) {
  char text[96];
  std::snprintf(text, sizeof text, "[%.3f, %.3f, %.3f]", p.x(), p.y(), p.z());
  return text;
}

// Furniture must stay inside the footprint and below the height limit.
void check_furniture_box(const SceneConfig& config, const SceneObjectConfig& object, const SceneBox& box,
                         ConfigSection& boxes, std::size_t index) {
  const Eigen::Isometry3d pose = world_from_box(object, box);
  const std::string key = boxes.key_path("boxes") + "[" + std::to_string(index) + "]";
  const io::ConfigValue value = boxes.get("boxes")[index];
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d corner =
        pose * (0.5 * box.size).cwiseProduct(Eigen::Vector3d((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
    const bool inside = (corner.head<2>().array() >= config.furniture_min.array() - 1e-9).all() &&
                        (corner.head<2>().array() <= config.furniture_max.array() + 1e-9).all();
    if (!inside) {
      boxes.fail_at(key, "reaches outside furniture_footprint (world corner " + point_text(corner) + ")", value);
    }
    if (corner.z() >= config.max_furniture_top) {
      boxes.fail_at(key, "reaches max_furniture_top (world corner " + point_text(corner) + ")", value);
    }
  }
}

SceneObjectConfig read_object(ConfigSection& section, const SceneConfig& config,
                              const std::set<std::string>& materials) {
  section.allow_only({"name", "kind", "origin", "yaw_deg", "scored", "boxes"});
  SceneObjectConfig object;
  object.name = section.text("name", kRequired);
  if (object.name.empty()) section.fail("name", "must not be empty");
  object.kind = section.choice<ObjectKind>("kind", kRequired, kObjectKinds);
  object.origin = section.numbers("origin", 3, Eigen::VectorXd(object.origin), kCoordinate);
  object.yaw = section.number("yaw_deg", 0.0, kYawDeg) * kDegree;
  object.scored = section.boolean("scored", object.scored);
  std::vector<ConfigSection> boxes = section.sections("boxes");
  if (boxes.empty()) section.fail("boxes", "is required: a non-empty list of boxes");
  for (ConfigSection& box : boxes) object.boxes.push_back(read_box(box, materials));
  if (object.kind == ObjectKind::furniture) {
    for (std::size_t b = 0; b < object.boxes.size(); ++b) check_furniture_box(config, object, object.boxes[b], section, b);
  }
  return object;
}

RegionConfig read_region(ConfigSection& section, const std::set<std::string>& objects) {
  section.allow_only({"name", "object", "margin", "z"});
  RegionConfig region;
  region.name = section.text("name", kRequired);
  if (region.name.empty()) section.fail("name", "must not be empty");
  region.object = section.text("object", kRequired);
  if (!objects.contains(region.object)) section.fail("object", "names no object under 'objects'");
  region.margin = section.number("margin", kRequired, Range{0.0, 10.0});
  const Eigen::VectorXd heights = section.numbers("z", 2, kRequired, kCoordinate);
  if (!(heights[1] > heights[0])) section.fail("z", "must be [z_min, z_max] with z_max > z_min");
  region.z_min = heights[0];
  region.z_max = heights[1];
  return region;
}

SceneConfig parse(ConfigSection& root) {
  root.allow_only({"furniture_footprint", "max_furniture_top", "materials", "objects", "regions"});
  SceneConfig config;
  ConfigSection footprint = root.section("furniture_footprint");
  footprint.allow_only({"min", "max"});
  if (!root.has("furniture_footprint")) root.fail("furniture_footprint", "is required: {min: [x, y], max: [x, y]}");
  config.furniture_min = footprint.numbers("min", 2, kRequired, kCoordinate);
  config.furniture_max = footprint.numbers("max", 2, kRequired, kCoordinate);
  if ((config.furniture_max.array() <= config.furniture_min.array()).any()) {
    root.fail("furniture_footprint", "must have max above min in x and y");
  }
  config.max_furniture_top = root.number("max_furniture_top", kRequired, Range{0.0, 10.0});

  std::set<std::string> material_names;
  for (auto& [name, section] : root.named_sections("materials")) {
    config.materials.push_back(read_material(name, section));
    material_names.insert(name);
  }
  if (material_names.empty()) root.fail("materials", "is required: a mapping of names to materials");

  std::vector<ConfigSection> objects = root.sections("objects");
  if (objects.empty()) root.fail("objects", "is required: a non-empty list of objects");
  std::set<std::string> object_names;
  for (ConfigSection& section : objects) {
    SceneObjectConfig object = read_object(section, config, material_names);
    if (!object_names.insert(object.name).second) section.fail("name", "is a duplicate object name");
    config.objects.push_back(std::move(object));
  }

  std::set<std::string> region_names;
  for (ConfigSection& section : root.sections("regions")) {
    RegionConfig region = read_region(section, object_names);
    if (!region_names.insert(region.name).second) section.fail("name", "is a duplicate region name");
    config.regions.push_back(std::move(region));
  }
  return config;
}

}  // namespace

SceneConfig load_scene_config(const std::filesystem::path& path) {
  ConfigSection root(io::load_yaml_file(path.string()), "", path.string());
  return parse(root);
}

}  // namespace stealthcov::recon
