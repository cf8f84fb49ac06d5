// The GLB of a mesh, parsed back: the header and chunks as glTF 2.0 lays them out, the document's
// accessors and views, and the binary data (z-up world stored y-up, colours linear, indices).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

#include "stealthcov/io/glb.hpp"

namespace stealthcov::io {
namespace {

std::uint32_t u32(const std::vector<std::uint8_t>& bytes, std::size_t at) {
  std::uint32_t value = 0;
  for (int k = 0; k < 4; ++k) value |= static_cast<std::uint32_t>(bytes.at(at + k)) << (8 * k);
  return value;
}

float f32(const std::vector<std::uint8_t>& bytes, std::size_t at) {
  const std::uint32_t bits = u32(bytes, at);
  float value;
  std::memcpy(&value, &bits, 4);
  return value;
}

struct Glb {
  nlohmann::json document;
  std::vector<std::uint8_t> bin;
};

Glb parse(const std::vector<std::uint8_t>& bytes) {
  EXPECT_EQ(u32(bytes, 0), 0x46546C67u);  // "glTF"
  EXPECT_EQ(u32(bytes, 4), 2u);
  EXPECT_EQ(u32(bytes, 8), bytes.size());
  const std::uint32_t json_length = u32(bytes, 12);
  EXPECT_EQ(u32(bytes, 16), 0x4E4F534Au);  // "JSON"
  EXPECT_EQ(json_length % 4, 0u);
  Glb glb;
  glb.document = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + json_length);
  const std::size_t bin_header = 20 + json_length;
  const std::uint32_t bin_length = u32(bytes, bin_header);
  EXPECT_EQ(u32(bytes, bin_header + 4), 0x004E4942u);  // "BIN\0"
  EXPECT_EQ(bin_length % 4, 0u);
  EXPECT_EQ(bin_header + 8 + bin_length, bytes.size());
  glb.bin.assign(bytes.begin() + bin_header + 8, bytes.end());
  return glb;
}

TEST(Glb, HoldsTheMeshZUpAsFoxgloveTurnsAYUpScene) {
  const recon::LabelledMesh mesh{.vertices = {{1, 2, 3}, {-1, 0, 0.5}, {0, -4, 2}, {0, 0, 0}},
                                 .vertex_colors = {{1, 0, 0}, {0, 1, 0}, {0.5, 0.5, 0.5}, {0, 0, 1}},
                                 .triangles = {{0, 1, 2}, {0, 2, 3}}};
  const Glb glb = parse(glb_from_mesh(mesh));
  const nlohmann::json& d = glb.document;
  EXPECT_EQ(d["asset"]["version"], "2.0");
  const nlohmann::json& primitive = d["meshes"][0]["primitives"][0];
  EXPECT_EQ(primitive["mode"], 4);
  const nlohmann::json& position = d["accessors"][primitive["attributes"]["POSITION"].get<int>()];
  const nlohmann::json& color = d["accessors"][primitive["attributes"]["COLOR_0"].get<int>()];
  const nlohmann::json& indices = d["accessors"][primitive["indices"].get<int>()];
  EXPECT_EQ(position["count"], 4);
  EXPECT_EQ(position["type"], "VEC3");
  EXPECT_EQ(color["count"], 4);
  EXPECT_EQ(color["normalized"], true);
  EXPECT_EQ(indices["count"], 6);
  EXPECT_EQ(d["buffers"][0]["byteLength"].get<std::size_t>(), glb.bin.size());
  const auto offset = [&](const nlohmann::json& accessor) {
    const nlohmann::json& view = d["bufferViews"][accessor["bufferView"].get<int>()];
    EXPECT_EQ(view["byteOffset"].get<std::size_t>() % 4, 0u);
    EXPECT_LE(view["byteOffset"].get<std::size_t>() + view["byteLength"].get<std::size_t>(), glb.bin.size());
    return view["byteOffset"].get<std::size_t>();
  };

  // A world point (x, y, z) is stored (x, z, −y): turned +90° about x it is (x, y, z) again.
  const std::size_t p = offset(position);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3f stored(f32(glb.bin, p + 12 * i), f32(glb.bin, p + 12 * i + 4), f32(glb.bin, p + 12 * i + 8));
    const Eigen::Vector3f turned(stored.x(), -stored.z(), stored.y());
    EXPECT_EQ(turned, mesh.vertices[i]) << i;
  }
  EXPECT_EQ(position["min"], nlohmann::json({-1.0, 0.0, -2.0}));
  EXPECT_EQ(position["max"], nlohmann::json({1.0, 3.0, 4.0}));

  // sRGB 0.5 is linear 0.214; 1 and 0 stay.
  const std::size_t c = offset(color);
  EXPECT_EQ(glb.bin[c + 0], 255);
  EXPECT_EQ(glb.bin[c + 1], 0);
  EXPECT_EQ(glb.bin[c + 3], 255);
  EXPECT_EQ(glb.bin[c + 8], static_cast<std::uint8_t>(std::lround(255 * std::pow((0.5 + 0.055) / 1.055, 2.4))));

  const std::size_t k = offset(indices);
  std::vector<std::uint32_t> read;
  for (int i = 0; i < 6; ++i) read.push_back(u32(glb.bin, k + 4 * i));
  EXPECT_EQ(read, (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}));
}

TEST(Glb, AMeshWithoutColoursHasNoColourAttributeAndABadIndexThrows) {
  recon::LabelledMesh mesh{.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, .triangles = {{0, 1, 2}}};
  const Glb glb = parse(glb_from_mesh(mesh));
  EXPECT_FALSE(glb.document["meshes"][0]["primitives"][0]["attributes"].contains("COLOR_0"));
  mesh.triangles.push_back({0, 1, 3});
  EXPECT_THROW(glb_from_mesh(mesh), std::invalid_argument);
}

}  // namespace
}  // namespace stealthcov::io
