#pragma once
// A triangle mesh as a minimal binary glTF 2.0 (GLB): one node, one mesh, one indexed triangle
// primitive with POSITION, COLOR_0 (when the mesh has colours) and an unlit material, so that
// Foxglove's and Lichtblick's 3D panels draw it as a foxglove.ModelPrimitive
// (media type model/gltf-binary).
#include <cstdint>
#include <vector>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::io {

// glTF is y-up; Foxglove and Lichtblick turn a glTF scene +90° about x to make it z-up, so a
// world point (x, y, z) is stored as (x, z, −y). Colours (sRGB in the mesh) are stored linear, as
// glTF wants them. Throws std::invalid_argument when a triangle names a missing vertex.
std::vector<std::uint8_t> glb_from_mesh(const recon::LabelledMesh& mesh);

}  // namespace stealthcov::io
