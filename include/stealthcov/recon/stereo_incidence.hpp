#pragma once
// The angle at which each pixel's ray meets the surface that a depth map describes around it.
// Stereo depth degrades as that angle grows: the matching window assumes a surface facing the
// camera, so on a surface seen at a grazing angle it spans a wide range of depths, and the match
// it finds lies off the surface by more than the disparity's sub-pixel error says. Multi-view
// stereo systems drop such depths (e.g. COLMAP's fusion bounds the normal error; MVSNet-style
// fusion filters by geometric consistency); here the angle is judged from the depth map alone.
//
// The surface around a pixel is the plane fitted by least squares to the inverse depth over a
// square window of pixels: a plane n·X = c in camera coordinates has 1/z = (n·r)/c along the ray
// r = ((u − cx)/fx, (v − cy)/fy, 1), linear in the ray's coordinates, so the fit is exact for a
// plane and its coefficients are n/c.
#include <vector>

#include "stealthcov/recon/types.hpp"

namespace stealthcov::recon {

struct IncidenceParams {
  int window = 9;  // pixels, odd: the side of the square the plane is fitted over
  // Of the window's pixels, the fraction that must have a depth for the pixel to be judged.
  double min_fill = 0.5;
};

// Radians in [0, π/2] between each pixel's ray and the normal of the plane fitted around it;
// negative where the pixel has no depth (0), the window holds too few depths, or they lie too near
// a line to fix a plane. Throws std::invalid_argument when the depth map's size does not match k or
// the window is not an odd number ≥ 3.
std::vector<float> incidence_angles(const std::vector<float>& depth, const CameraIntrinsics& k,
                                    const IncidenceParams& params = {});

}  // namespace stealthcov::recon
