#include "stealthcov/recon/scene.hpp"

#include <algorithm>
#include <array>
#include <map>
#include <stdexcept>
#include <utility>

namespace stealthcov::recon {

Eigen::Isometry3d world_from_box(const SceneObjectConfig& object, const SceneBox& box) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translate(object.origin).rotate(Eigen::AngleAxisd(object.yaw, Eigen::Vector3d::UnitZ()));
  pose.translate(box.centre).rotate(Eigen::AngleAxisd(box.yaw, Eigen::Vector3d::UnitZ()));
  return pose;
}

namespace {

Region region_over_object(const SceneConfig& config, const RegionConfig& region) {
  const auto object = std::find_if(config.objects.begin(), config.objects.end(),
                                   [&](const SceneObjectConfig& o) { return o.name == region.object; });
  if (object == config.objects.end()) {
    throw std::runtime_error("scene region '" + region.name + "': no object '" + region.object + "'");
  }
  Eigen::Isometry3d world_from_object = Eigen::Isometry3d::Identity();
  world_from_object.translate(object->origin).rotate(Eigen::AngleAxisd(object->yaw, Eigen::Vector3d::UnitZ()));
  Eigen::AlignedBox2d footprint;
  for (const SceneBox& box : object->boxes) {
    const Eigen::Isometry3d object_from_box = world_from_object.inverse() * world_from_box(*object, box);
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d corner =
          (0.5 * box.size).cwiseProduct(Eigen::Vector3d((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
      footprint.extend((object_from_box * corner).head<2>());
    }
  }
  const Eigen::Vector2d grow = Eigen::Vector2d::Constant(region.margin);
  const double frame_z = object->origin.z();
  return {.name = region.name,
          .frame_from_world = world_from_object.inverse(),
          .box = Eigen::AlignedBox3d(Eigen::Vector3d((footprint.min() - grow).x(), (footprint.min() - grow).y(),
                                                     region.z_min - frame_z),
                                     Eigen::Vector3d((footprint.max() + grow).x(), (footprint.max() + grow).y(),
                                                     region.z_max - frame_z))};
}

}  // namespace

SceneConfig with_flat_furniture(SceneConfig config) {
  std::map<std::string, std::string> flat_name;
  for (SceneObjectConfig& object : config.objects) {
    if (object.kind != ObjectKind::furniture) continue;
    for (SceneBox& box : object.boxes) {
      auto [it, inserted] = flat_name.try_emplace(box.material, box.material + " (flat)");
      if (inserted) {
        const auto source = std::find_if(config.materials.begin(), config.materials.end(),
                                         [&](const Material& m) { return m.name == box.material; });
        if (source == config.materials.end()) {
          throw std::runtime_error("scene object '" + object.name + "': unknown material '" + box.material + "'");
        }
        Material flat = *source;
        flat.name = it->second;
        flat.texture = TextureKind::flat;
        config.materials.push_back(std::move(flat));
      }
      box.material = it->second;
    }
  }
  return config;
}

Scene Scene::from_config(const SceneConfig& config) {
  Scene scene;
  scene.materials_ = config.materials;
  std::map<std::string, int> material_index;
  for (std::size_t i = 0; i < config.materials.size(); ++i) material_index[config.materials[i].name] = static_cast<int>(i);

  LabelledMesh& mesh = scene.mesh_;
  for (const SceneObjectConfig& object : config.objects) {
    const int object_id = static_cast<int>(mesh.object_names.size());
    mesh.object_names.push_back(object.name);
    scene.object_scored_.push_back(object.scored);
    for (const SceneBox& box : object.boxes) {
      const auto material = material_index.find(box.material);
      if (material == material_index.end()) {
        throw std::runtime_error("scene object '" + object.name + "': unknown material '" + box.material + "'");
      }
      const Eigen::Isometry3d pose = world_from_box(object, box);
      const Eigen::Matrix3d rotation = pose.linear();
      const Eigen::Vector3d half = 0.5 * box.size;

      // Corner i has local coordinate sign (bit0: x, bit1: y, bit2: z).
      const int first_vertex = static_cast<int>(mesh.vertices.size());
      for (int i = 0; i < 8; ++i) {
        const Eigen::Vector3d local((i & 1) ? half.x() : -half.x(), (i & 2) ? half.y() : -half.y(),
                                    (i & 4) ? half.z() : -half.z());
        mesh.vertices.push_back((pose * local).cast<float>());
      }
      for (int axis = 0; axis < 3; ++axis) {
        const int a = (axis + 1) % 3, b = (axis + 2) % 3;
        // Wood grain and planks run along the longer edge of the face.
        const int s = box.size[a] >= box.size[b] ? a : b;
        FaceTexture texture;
        texture.material = material->second;
        texture.s_axis = rotation.col(s).cast<float>();
        texture.t_axis = rotation.col(s == a ? b : a).cast<float>();
        for (int side = 0; side < 2; ++side) {
          std::array<int, 4> quad;
          const std::array<std::pair<int, int>, 4> cycle{{{0, 0}, {1, 0}, {1, 1}, {0, 1}}};
          for (int k = 0; k < 4; ++k) {
            quad[k] = first_vertex + (side << axis) + (cycle[k].first << a) + (cycle[k].second << b);
          }
          // Local axes (axis, a, b) are a cyclic permutation of (x, y, z), so this cycle turns
          // counter-clockwise about +axis; reverse it on the negative side to face outwards.
          if (side == 0) std::swap(quad[1], quad[3]);
          mesh.triangles.emplace_back(quad[0], quad[1], quad[2]);
          mesh.triangles.emplace_back(quad[0], quad[2], quad[3]);
          mesh.triangle_object.insert(mesh.triangle_object.end(), 2, object_id);
          scene.faces_.insert(scene.faces_.end(), 2, texture);
        }
      }
    }
  }
  for (const RegionConfig& region : config.regions) scene.regions_.push_back(region_over_object(config, region));
  return scene;
}

Scene Scene::from_yaml(const std::filesystem::path& path) { return from_config(load_scene_config(path)); }

Scene Scene::from_mesh(LabelledMesh mesh) {
  const auto n_vertices = static_cast<int>(mesh.vertices.size());
  const auto n_objects = static_cast<int>(mesh.object_names.size());
  if (!mesh.vertex_colors.empty() && mesh.vertex_colors.size() != mesh.vertices.size()) {
    throw std::invalid_argument("Scene::from_mesh: vertex_colors must be empty or one per vertex");
  }
  if (mesh.triangle_object.size() != mesh.triangles.size()) {
    throw std::invalid_argument("Scene::from_mesh: triangle_object must have one entry per triangle");
  }
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    if (tri.minCoeff() < 0 || tri.maxCoeff() >= n_vertices) {
      throw std::invalid_argument("Scene::from_mesh: triangle " + std::to_string(t) + " has a vertex index out of range");
    }
    if (mesh.triangle_object[t] < 0 || mesh.triangle_object[t] >= n_objects) {
      throw std::invalid_argument("Scene::from_mesh: triangle " + std::to_string(t) + " has an object id out of range");
    }
  }
  Scene scene;
  Material material;
  if (mesh.vertex_colors.empty()) {
    material.name = "grey";
  } else {
    material.name = "vertex_color";
    material.texture = TextureKind::vertex_color;
  }
  scene.materials_.push_back(material);
  scene.faces_.resize(mesh.triangles.size());
  scene.object_scored_.assign(mesh.object_names.size(), 1);
  scene.mesh_ = std::move(mesh);
  return scene;
}

int Scene::object_id(const std::string& name) const {
  const auto it = std::find(mesh_.object_names.begin(), mesh_.object_names.end(), name);
  return it == mesh_.object_names.end() ? -1 : static_cast<int>(it - mesh_.object_names.begin());
}

Eigen::Vector3f Scene::albedo(int triangle, const Eigen::Vector3f& point, float b1, float b2) const {
  const FaceTexture& face = faces_[triangle];
  const Material& material = materials_[face.material];
  if (material.texture == TextureKind::vertex_color) {
    const Eigen::Vector3i& tri = mesh_.triangles[triangle];
    return (1.0f - b1 - b2) * mesh_.vertex_colors[tri[0]] + b1 * mesh_.vertex_colors[tri[1]] +
           b2 * mesh_.vertex_colors[tri[2]];
  }
  return material.albedo(point.dot(face.s_axis), point.dot(face.t_axis));
}

LabelledMesh Scene::textured_mesh(double max_edge) const {
  if (!(max_edge > 0.0)) throw std::invalid_argument("Scene::textured_mesh: max_edge must be positive");
  const float max_edge_sq = static_cast<float>(max_edge * max_edge);

  LabelledMesh out;
  out.object_names = mesh_.object_names;
  // A point of the source triangle as barycentric coordinates (b1, b2); midpoints of shared edges
  // come out bit-identical, so the map shares vertices between neighbouring sub-triangles.
  using Bary = std::pair<float, float>;
  std::map<Bary, int> vertex_of;
  std::vector<std::array<Bary, 3>> stack;

  for (std::size_t t = 0; t < mesh_.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh_.triangles[t];
    const Eigen::Vector3f& p0 = mesh_.vertices[tri[0]];
    const Eigen::Vector3f e1 = mesh_.vertices[tri[1]] - p0;
    const Eigen::Vector3f e2 = mesh_.vertices[tri[2]] - p0;
    const auto position = [&](const Bary& b) -> Eigen::Vector3f { return p0 + b.first * e1 + b.second * e2; };
    const auto vertex = [&](const Bary& b) {
      const auto [it, inserted] = vertex_of.try_emplace(b, static_cast<int>(out.vertices.size()));
      if (inserted) {
        const Eigen::Vector3f p = position(b);
        out.vertices.push_back(p);
        out.vertex_colors.push_back(albedo(static_cast<int>(t), p, b.first, b.second));
      }
      return it->second;
    };

    vertex_of.clear();
    stack.push_back({Bary{0.0f, 0.0f}, Bary{1.0f, 0.0f}, Bary{0.0f, 1.0f}});
    while (!stack.empty()) {
      const std::array<Bary, 3> corners = stack.back();
      stack.pop_back();
      int longest = 0;
      float longest_sq = 0.0f;
      for (int k = 0; k < 3; ++k) {
        const float len_sq = (position(corners[(k + 1) % 3]) - position(corners[k])).squaredNorm();
        if (len_sq > longest_sq) {
          longest_sq = len_sq;
          longest = k;
        }
      }
      if (longest_sq <= max_edge_sq) {
        out.triangles.emplace_back(vertex(corners[0]), vertex(corners[1]), vertex(corners[2]));
        out.triangle_object.push_back(mesh_.triangle_object[t]);
        continue;
      }
      const Bary& a = corners[longest];
      const Bary& b = corners[(longest + 1) % 3];
      const Bary& c = corners[(longest + 2) % 3];
      const Bary mid{0.5f * (a.first + b.first), 0.5f * (a.second + b.second)};
      stack.push_back({a, mid, c});
      stack.push_back({mid, b, c});
    }
  }
  return out;
}

}  // namespace stealthcov::recon
