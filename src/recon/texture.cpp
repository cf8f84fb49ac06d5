// Procedural textures. Feature sizes stay at or above a few centimetres: a 320-pixel-wide view from
// 2 m covers about 1.2 cm per pixel and is sampled once per pixel, so finer detail would alias.
#include <cmath>
#include <cstdint>
#include <numbers>

#include "stealthcov/recon/scene.hpp"

namespace stealthcov::recon {
namespace {

// std::floor is a libm call on baseline x86-64 (no SSE4.1 roundss); textures need it per sample.
std::int32_t floor_int(float x) {
  const auto i = static_cast<std::int32_t>(x);
  return i - (x < static_cast<float>(i));
}

float hash01(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  std::uint32_t h = static_cast<std::uint32_t>(x) * 0x8da6b343u ^ static_cast<std::uint32_t>(y) * 0xd8163841u ^
                    seed * 0xcb1ab31fu;
  h ^= h >> 13;
  h *= 0x85ebca6bu;
  h ^= h >> 16;
  return static_cast<float>(h >> 8) * (1.0f / 16777216.0f);
}

// Smoothly interpolated lattice noise in [0,1) with unit feature size.
float value_noise(float x, float y, std::uint32_t seed) {
  const std::int32_t xi = floor_int(x), yi = floor_int(y);
  float fx = x - static_cast<float>(xi), fy = y - static_cast<float>(yi);
  fx = fx * fx * (3.0f - 2.0f * fx);
  fy = fy * fy * (3.0f - 2.0f * fy);
  const float a = hash01(xi, yi, seed), b = hash01(xi + 1, yi, seed);
  const float c = hash01(xi, yi + 1, seed), d = hash01(xi + 1, yi + 1, seed);
  return (a + (b - a) * fx) + ((c + (d - c) * fx) - (a + (b - a) * fx)) * fy;
}

Eigen::Vector3f mix(const Eigen::Vector3f& a, const Eigen::Vector3f& b, float w) { return a + (b - a) * w; }

Eigen::Vector3f plaster(const Material& m, float s, float t) {
  const float inv = 1.0f / m.scale;
  const float n = 0.65f * value_noise(s * inv, t * inv, 1u) + 0.35f * value_noise(4.0f * s * inv, 4.0f * t * inv, 2u);
  return mix(m.color2, m.color, n);
}

// Planks of width `scale` running along s, each with its own tint and a wavy grain.
Eigen::Vector3f wood(const Material& m, float s, float t) {
  const float u = t / m.scale;
  const std::int32_t plank = floor_int(u);
  const float across = u - static_cast<float>(plank);
  if (across < 0.03f) return m.color2 * 0.8f;  // seam between planks
  const float wobble = value_noise(s * 4.0f, u * 3.0f, 3u + static_cast<std::uint32_t>(plank));
  const float grain = 0.5f + 0.5f * std::sin(2.0f * std::numbers::pi_v<float> * (4.0f * across + 1.6f * wobble));
  const float tint = 0.88f + 0.24f * hash01(plank, 0, 4u);
  return mix(m.color, m.color2, 0.75f * grain * grain) * tint;
}

// Square tiles of edge `scale` with grout lines, a faint checker and per-tile variation.
Eigen::Vector3f tiles(const Material& m, float s, float t) {
  const float inv = 1.0f / m.scale;
  const std::int32_t i = floor_int(s * inv), j = floor_int(t * inv);
  const float fs = s * inv - static_cast<float>(i), ft = t * inv - static_cast<float>(j);
  constexpr float grout = 0.03f;
  if (fs < grout || ft < grout) return m.color2;
  const float checker = ((i + j) & 1) ? 0.86f : 1.0f;
  const float tint = 0.92f + 0.16f * hash01(i, j, 5u);
  const float mottle = 0.9f + 0.1f * value_noise(s * 12.0f, t * 12.0f, 6u);
  return m.color * (checker * tint * mottle);
}

Eigen::Vector3f fabric(const Material& m, float s, float t) {
  const float inv = 1.0f / m.scale;
  const float n = 0.6f * value_noise(s * inv, t * inv, 7u) + 0.4f * value_noise(3.0f * s * inv, 3.0f * t * inv, 8u);
  return mix(m.color2, m.color, n);
}

}  // namespace

Eigen::Vector3f Material::albedo(float s, float t) const {
  switch (texture) {
    case TextureKind::plaster:
      return plaster(*this, s, t);
    case TextureKind::wood:
      return wood(*this, s, t);
    case TextureKind::tiles:
      return tiles(*this, s, t);
    case TextureKind::fabric:
      return fabric(*this, s, t);
    case TextureKind::flat:
    case TextureKind::vertex_color:
      break;
  }
  return color;
}

}  // namespace stealthcov::recon
