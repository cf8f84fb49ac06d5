#pragma once
// The scene to reconstruct: a labelled triangle mesh and the procedural materials that colour it,
// built from a YAML description of boxes (configs/scenes/paper_room.yaml) or read from a mesh file.
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

enum class TextureKind { flat, plaster, wood, tiles, fabric, vertex_color };

// Surface colour as a procedural function of texture coordinates (s, t) in metres.
struct Material {
  std::string name;
  TextureKind texture = TextureKind::flat;
  Eigen::Vector3f color{0.7f, 0.7f, 0.7f};   // main colour, RGB in [0,1]
  Eigen::Vector3f color2{0.5f, 0.5f, 0.5f};  // grout, grain, blotches, weave shadow
  // Feature size in metres: tile edge (tiles), plank width (wood), blotch size (plaster, fabric).
  float scale = 0.1f;

  // Not meaningful for TextureKind::vertex_color (Scene::albedo interpolates the mesh colours).
  Eigen::Vector3f albedo(float s, float t) const;
};

// An oriented box in its object's frame; yaw (radians) turns it about its own vertical axis.
struct SceneBox {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double yaw = 0.0;
  std::string material;
};

// Structure (floor, walls) is exempt from the furniture footprint and height limits.
enum class ObjectKind { structure, furniture };

// A named object made of boxes; its frame sits at `origin`, turned by `yaw` (radians) about world z.
struct SceneObjectConfig {
  std::string name;
  ObjectKind kind = ObjectKind::furniture;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  std::vector<SceneBox> boxes;
  bool scored = true;  // false: its surface is not part of the ground truth scored for recall
};

// Box frame to world: the object's origin and yaw, then the box's centre and yaw in the object frame.
Eigen::Isometry3d world_from_box(const SceneObjectConfig& object, const SceneBox& box);

// The air over one object, scored apart (recall, floaters): the object's footprint (the bounding
// rectangle of its boxes in the object frame, so it turns with the object) grown by margin, between
// two world heights.
struct RegionConfig {
  std::string name;
  std::string object;
  double margin = 0.0;  // metres
  double z_min = 0.0;   // metres, world
  double z_max = 0.0;
};

struct SceneConfig {
  Eigen::Vector2d furniture_min{-4.0, -4.0};  // footprint every furniture box lies in
  Eigen::Vector2d furniture_max{4.0, 4.0};
  double max_furniture_top = 1.9;  // metres; every furniture box ends below this height
  std::vector<Material> materials;
  std::vector<SceneObjectConfig> objects;
  std::vector<RegionConfig> regions;
};

// The ablation without texture: every furniture box gets a flat copy of its material (its main
// colour); structure (floor, walls) keeps its own. Geometry is unchanged.
SceneConfig with_flat_furniture(SceneConfig config);
enum class SceneMaterials { textured, flat_furniture };

// Reads and validates a scene YAML (the format is documented in configs/scenes/paper_room.yaml).
// Unknown keys, wrong types, out-of-range values, unknown materials or region objects and
// furniture outside the footprint or above the height limit throw std::runtime_error naming the
// file, key and value.
SceneConfig load_scene_config(const std::filesystem::path& path);

// Immutable once built. Object ids index mesh().object_names.
class Scene {
 public:
  // One closed 12-triangle box per SceneBox. Throws std::runtime_error for an unknown material or
  // region object.
  static Scene from_config(const SceneConfig& config);
  static Scene from_yaml(const std::filesystem::path& path);
  // Takes the mesh as it is, coloured by its vertex colours (uniform grey where it has none).
  // Throws std::invalid_argument for out-of-range indices or labels.
  static Scene from_mesh(LabelledMesh mesh);
  // Any mesh Open3D reads (PLY, OBJ, glTF, ...) as a single object named after the file stem.
  static Scene from_mesh_file(const std::filesystem::path& path);

  const LabelledMesh& mesh() const { return mesh_; }
  // The config's regions in world coordinates (none for a scene read from a mesh).
  const std::vector<Region>& regions() const { return regions_; }
  const std::vector<Material>& materials() const { return materials_; }
  int triangle_material(int triangle) const { return faces_[triangle].material; }
  int object_id(const std::string& name) const;  // -1 if there is no such object
  // Whether the object's surface is scored for recall and completeness (every object of a mesh
  // file is); model surface near it still counts as precise.
  bool scored(int object) const { return object_scored_[object]; }

  // Surface colour at `point` on `triangle`, whose barycentric coordinates there are
  // (1 − b1 − b2, b1, b2) with respect to its vertices (as Embree reports u, v).
  Eigen::Vector3f albedo(int triangle, const Eigen::Vector3f& point, float b1, float b2) const;

  // The mesh with triangles bisected until no edge exceeds max_edge metres and the texture baked
  // into vertex colours: what scene.ply holds.
  LabelledMesh textured_mesh(double max_edge) const;

 private:
  struct FaceTexture {
    int material = 0;
    Eigen::Vector3f s_axis = Eigen::Vector3f::Zero();  // texture coordinates s = p·s_axis, t = p·t_axis
    Eigen::Vector3f t_axis = Eigen::Vector3f::Zero();
  };

  LabelledMesh mesh_;
  std::vector<Material> materials_;
  std::vector<FaceTexture> faces_;  // one per triangle
  std::vector<Region> regions_;
  std::vector<char> object_scored_;  // one per object
};

// Binary PLY with vertex colours (when the mesh has them), written through Open3D. Object labels
// are not stored. Throws std::runtime_error when the file cannot be written.
void write_ply(const LabelledMesh& mesh, const std::filesystem::path& path);
// A triangle mesh file in any format Open3D reads (PLY, OBJ, STL, OFF, glTF), every triangle in
// object 0 named after the file's stem. Throws std::runtime_error naming the file when it is
// missing, unreadable or holds no triangles.
LabelledMesh read_mesh(const std::filesystem::path& path);

}  // namespace stealthcov::recon
