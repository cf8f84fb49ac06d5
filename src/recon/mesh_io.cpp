// Mesh file input and output through Open3D.
#include <stdexcept>
#include <utility>

#include <open3d/geometry/TriangleMesh.h>
#include <open3d/io/TriangleMeshIO.h>

#include "stealthcov/recon/scene.hpp"

namespace stealthcov::recon {

Scene Scene::from_mesh_file(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw std::runtime_error(path.string() + ": no such mesh file");
  open3d::geometry::TriangleMesh o3d_mesh;
  if (!open3d::io::ReadTriangleMesh(path.string(), o3d_mesh) || o3d_mesh.triangles_.empty()) {
    throw std::runtime_error(path.string() + ": cannot read a triangle mesh from this file");
  }
  LabelledMesh mesh;
  mesh.vertices.reserve(o3d_mesh.vertices_.size());
  for (const Eigen::Vector3d& v : o3d_mesh.vertices_) mesh.vertices.push_back(v.cast<float>());
  if (o3d_mesh.HasVertexColors()) {
    mesh.vertex_colors.reserve(o3d_mesh.vertex_colors_.size());
    for (const Eigen::Vector3d& c : o3d_mesh.vertex_colors_) mesh.vertex_colors.push_back(c.cast<float>());
  }
  mesh.triangles = o3d_mesh.triangles_;
  mesh.triangle_object.assign(mesh.triangles.size(), 0);
  mesh.object_names = {path.stem().string()};
  return from_mesh(std::move(mesh));
}

void write_ply(const LabelledMesh& mesh, const std::filesystem::path& path) {
  open3d::geometry::TriangleMesh o3d_mesh;
  o3d_mesh.vertices_.reserve(mesh.vertices.size());
  for (const Eigen::Vector3f& v : mesh.vertices) o3d_mesh.vertices_.push_back(v.cast<double>());
  o3d_mesh.vertex_colors_.reserve(mesh.vertex_colors.size());
  for (const Eigen::Vector3f& c : mesh.vertex_colors) o3d_mesh.vertex_colors_.push_back(c.cast<double>());
  o3d_mesh.triangles_ = mesh.triangles;
  if (!open3d::io::WriteTriangleMeshToPLY(path.string(), o3d_mesh, /*write_ascii=*/false, /*compressed=*/false,
                                          /*write_vertex_normals=*/false, /*write_vertex_colors=*/true,
                                          /*write_triangle_uvs=*/false, /*print_progress=*/false)) {
    throw std::runtime_error(path.string() + ": cannot write the PLY file");
  }
}

}  // namespace stealthcov::recon
