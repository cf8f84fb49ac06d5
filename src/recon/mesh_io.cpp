// Meshes through Open3D: file input and output, and the simplified copy for display.
#include <fstream>
#include <stdexcept>
#include <utility>

#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>

#include "stealthcov/recon/display_mesh.hpp"
#include "stealthcov/recon/scene.hpp"

namespace stealthcov::recon {
namespace {

open3d::geometry::TriangleMesh to_open3d(const LabelledMesh& mesh) {
  open3d::geometry::TriangleMesh o3d_mesh;
  o3d_mesh.vertices_.reserve(mesh.vertices.size());
  for (const Eigen::Vector3f& v : mesh.vertices) o3d_mesh.vertices_.push_back(v.cast<double>());
  o3d_mesh.vertex_colors_.reserve(mesh.vertex_colors.size());
  for (const Eigen::Vector3f& c : mesh.vertex_colors) o3d_mesh.vertex_colors_.push_back(c.cast<double>());
  o3d_mesh.triangles_ = mesh.triangles;
  return o3d_mesh;
}

// Every triangle in object 0; colours only where the mesh has them.
LabelledMesh from_open3d(const open3d::geometry::TriangleMesh& o3d_mesh, std::vector<std::string> object_names) {
  LabelledMesh mesh;
  mesh.vertices.reserve(o3d_mesh.vertices_.size());
  for (const Eigen::Vector3d& v : o3d_mesh.vertices_) mesh.vertices.push_back(v.cast<float>());
  if (o3d_mesh.HasVertexColors()) {
    mesh.vertex_colors.reserve(o3d_mesh.vertex_colors_.size());
    for (const Eigen::Vector3d& c : o3d_mesh.vertex_colors_) mesh.vertex_colors.push_back(c.cast<float>());
  }
  mesh.triangles = o3d_mesh.triangles_;
  mesh.triangle_object.assign(mesh.triangles.size(), 0);
  mesh.object_names = std::move(object_names);
  return mesh;
}

}  // namespace

LabelledMesh read_mesh(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw std::runtime_error(path.string() + ": no such mesh file");
  open3d::geometry::TriangleMesh o3d_mesh;
  if (!open3d::io::ReadTriangleMesh(path.string(), o3d_mesh) || o3d_mesh.triangles_.empty()) {
    throw std::runtime_error(path.string() + ": cannot read a triangle mesh from this file");
  }
  return from_open3d(o3d_mesh, {path.stem().string()});
}

Scene Scene::from_mesh_file(const std::filesystem::path& path) { return from_mesh(read_mesh(path)); }

void write_ply(const LabelledMesh& mesh, const std::filesystem::path& path) {
  // Open3D refuses to write a mesh without vertices (a stereo model before its first depth frame).
  if (mesh.vertices.empty()) {
    std::ofstream out(path);
    out << "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 0\nproperty list uchar int vertex_indices\nend_header\n";
    if (!out) throw std::runtime_error(path.string() + ": cannot write the PLY file");
    return;
  }
  if (!open3d::io::WriteTriangleMeshToPLY(path.string(), to_open3d(mesh), /*write_ascii=*/false, /*compressed=*/false,
                                          /*write_vertex_normals=*/false, /*write_vertex_colors=*/true,
                                          /*write_triangle_uvs=*/false, /*print_progress=*/false)) {
    throw std::runtime_error(path.string() + ": cannot write the PLY file");
  }
}

LabelledMesh simplify_for_display(const LabelledMesh& mesh, double voxel) {
  if (!(voxel > 0)) throw std::invalid_argument("simplify_for_display: voxel must be positive");
  if (mesh.triangles.empty()) return {.object_names = mesh.object_names};
  const auto simplified = to_open3d(mesh).SimplifyVertexClustering(
      voxel, open3d::geometry::MeshBase::SimplificationContraction::Average);
  return from_open3d(*simplified, mesh.object_names);
}

}  // namespace stealthcov::recon
