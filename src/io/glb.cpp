#include "stealthcov/io/glb.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

namespace stealthcov::io {
namespace {

constexpr std::uint32_t kMagic = 0x46546C67;      // "glTF"
constexpr std::uint32_t kJsonChunk = 0x4E4F534A;  // "JSON"
constexpr std::uint32_t kBinChunk = 0x004E4942;   // "BIN\0"
constexpr int kFloat = 5126, kUnsignedByte = 5121, kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
constexpr int kTriangles = 4;

void put_u32(std::vector<std::uint8_t>& out, std::uint32_t value) {
  for (int k = 0; k < 4; ++k) out.push_back(static_cast<std::uint8_t>(value >> (8 * k)));
}

template <class Number>
void put(std::vector<std::uint8_t>& out, Number value) {
  static_assert(sizeof(Number) == 4);
  std::uint32_t bits;
  std::memcpy(&bits, &value, 4);
  put_u32(out, bits);
}

// Chunks are 4-byte aligned: JSON padded with spaces, binary with zeros.
void pad(std::vector<std::uint8_t>& bytes, std::uint8_t with) {
  while (bytes.size() % 4 != 0) bytes.push_back(with);
}

std::uint8_t linear_byte(float srgb) {
  const float c = std::isnan(srgb) ? 0.0f : std::clamp(srgb, 0.0f, 1.0f);
  const float linear = c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
  return static_cast<std::uint8_t>(std::lround(255.0f * linear));
}

}  // namespace

std::vector<std::uint8_t> glb_from_mesh(const recon::LabelledMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  const bool coloured = mesh.vertex_colors.size() == n && n > 0;
  std::vector<std::uint8_t> bin;
  std::array<float, 3> lo{}, hi{};
  lo.fill(std::numeric_limits<float>::max());
  hi.fill(std::numeric_limits<float>::lowest());
  for (const Eigen::Vector3f& v : mesh.vertices) {
    const std::array<float, 3> stored{v.x(), v.z(), -v.y()};
    for (int k = 0; k < 3; ++k) {
      put(bin, stored[k]);
      lo[k] = std::min(lo[k], stored[k]);
      hi[k] = std::max(hi[k], stored[k]);
    }
  }
  const std::size_t positions_bytes = bin.size();
  if (coloured) {
    // RGBA, so that each vertex's colour is 4-byte aligned as glTF asks of vertex attributes.
    for (const Eigen::Vector3f& c : mesh.vertex_colors) {
      for (int k = 0; k < 3; ++k) bin.push_back(linear_byte(c[k]));
      bin.push_back(255);
    }
  }
  const std::size_t indices_offset = bin.size();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || static_cast<std::size_t>(t[k]) >= n) {
        throw std::invalid_argument("glb_from_mesh: triangle index " + std::to_string(t[k]) + " outside the " +
                                    std::to_string(n) + " vertices");
      }
      put(bin, static_cast<std::uint32_t>(t[k]));
    }
  }
  const std::size_t indices_bytes = bin.size() - indices_offset;

  using nlohmann::json;
  json buffer_views = json::array({{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", positions_bytes}, {"target", kArrayBuffer}}});
  json accessors = json::array({{{"bufferView", 0}, {"componentType", kFloat}, {"count", n}, {"type", "VEC3"}}});
  if (n > 0) {
    accessors[0]["min"] = lo;
    accessors[0]["max"] = hi;
  }
  json attributes = {{"POSITION", 0}};
  if (coloured) {
    buffer_views.push_back({{"buffer", 0}, {"byteOffset", positions_bytes}, {"byteLength", 4 * n}, {"target", kArrayBuffer}});
    accessors.push_back({{"bufferView", 1}, {"componentType", kUnsignedByte}, {"normalized", true}, {"count", n}, {"type", "VEC4"}});
    attributes["COLOR_0"] = 1;
  }
  const std::size_t index_view = buffer_views.size();
  buffer_views.push_back({{"buffer", 0}, {"byteOffset", indices_offset}, {"byteLength", indices_bytes}, {"target", kElementArrayBuffer}});
  accessors.push_back({{"bufferView", index_view}, {"componentType", kUnsignedInt}, {"count", 3 * mesh.triangles.size()}, {"type", "SCALAR"}});
  const json document = {
      {"asset", {{"version", "2.0"}, {"generator", "stealthcov"}}},
      {"extensionsUsed", {"KHR_materials_unlit"}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}}}},
      {"materials", {{{"pbrMetallicRoughness", {{"baseColorFactor", {1, 1, 1, 1}}, {"metallicFactor", 0}, {"roughnessFactor", 1}}},
                      {"doubleSided", true},
                      {"extensions", {{"KHR_materials_unlit", json::object()}}}}}},
      {"meshes", {{{"primitives", {{{"attributes", attributes}, {"indices", accessors.size() - 1}, {"material", 0}, {"mode", kTriangles}}}}}}},
      {"buffers", {{{"byteLength", bin.size()}}}},
      {"bufferViews", buffer_views},
      {"accessors", accessors}};
  const std::string text = document.dump();
  std::vector<std::uint8_t> json_chunk(text.begin(), text.end());
  pad(json_chunk, ' ');
  pad(bin, 0);

  std::vector<std::uint8_t> glb;
  glb.reserve(12 + 8 + json_chunk.size() + 8 + bin.size());
  put_u32(glb, kMagic);
  put_u32(glb, 2);
  put_u32(glb, static_cast<std::uint32_t>(12 + 8 + json_chunk.size() + 8 + bin.size()));
  put_u32(glb, static_cast<std::uint32_t>(json_chunk.size()));
  put_u32(glb, kJsonChunk);
  glb.insert(glb.end(), json_chunk.begin(), json_chunk.end());
  put_u32(glb, static_cast<std::uint32_t>(bin.size()));
  put_u32(glb, kBinChunk);
  glb.insert(glb.end(), bin.begin(), bin.end());
  return glb;
}

}  // namespace stealthcov::io
