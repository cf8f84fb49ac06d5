#pragma once
// A lighter copy of a mesh for display (the live interface draws the model as it grows).
#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

// Vertex clustering on a grid of `voxel` metres (Open3D's SimplifyVertexClustering, colours
// averaged). Every triangle of the result belongs to object 0; the object names are kept.
LabelledMesh simplify_for_display(const LabelledMesh& mesh, double voxel = 0.05);

}  // namespace stealthcov::recon
