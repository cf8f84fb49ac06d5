#include "stealthcov/recon/display_mesh.hpp"

#include <stdexcept>

#include <open3d/geometry/TriangleMesh.h>

namespace stealthcov::recon {

LabelledMesh simplify_for_display(const LabelledMesh& mesh, double voxel) {
  if (!(voxel > 0)) throw std::invalid_argument("simplify_for_display: voxel must be positive");
  LabelledMesh out;
  out.object_names = mesh.object_names;
  if (mesh.triangles.empty()) return out;
  open3d::geometry::TriangleMesh o3d_mesh;
  o3d_mesh.vertices_.reserve(mesh.vertices.size());
  for (const Eigen::Vector3f& v : mesh.vertices) o3d_mesh.vertices_.push_back(v.cast<double>());
  o3d_mesh.vertex_colors_.reserve(mesh.vertex_colors.size());
  for (const Eigen::Vector3f& c : mesh.vertex_colors) o3d_mesh.vertex_colors_.push_back(c.cast<double>());
  o3d_mesh.triangles_ = mesh.triangles;
  const auto simplified = o3d_mesh.SimplifyVertexClustering(
      voxel, open3d::geometry::MeshBase::SimplificationContraction::Average);
  out.vertices.reserve(simplified->vertices_.size());
  for (const Eigen::Vector3d& v : simplified->vertices_) out.vertices.push_back(v.cast<float>());
  out.vertex_colors.reserve(simplified->vertex_colors_.size());
  for (const Eigen::Vector3d& c : simplified->vertex_colors_) out.vertex_colors.push_back(c.cast<float>());
  out.triangles = simplified->triangles_;
  out.triangle_object.assign(out.triangles.size(), 0);
  return out;
}

}  // namespace stealthcov::recon
