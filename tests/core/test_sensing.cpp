#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/grid.hpp"
#include "stealthcov/core/sensing.hpp"

namespace stealthcov::core {
namespace {

TEST(Geometry, OpticalAxisDerivativesMatchFiniteDifferences) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> yaw(-3.1, 3.1), pitch(0.05, 1.55);
  for (int trial = 0; trial < 100; ++trial) {
    const double h = yaw(rng), v = pitch(rng), eps = 1e-6;
    const Matrix32 jac = optical_axis_jacobian(h, v);
    const Vector3 d_yaw = (optical_axis(h + eps, v) - optical_axis(h - eps, v)) / (2 * eps);
    const Vector3 d_pitch = (optical_axis(h, v + eps) - optical_axis(h, v - eps)) / (2 * eps);
    EXPECT_LT((jac.col(0) - d_yaw).norm(), 1e-9);
    EXPECT_LT((jac.col(1) - d_pitch).norm(), 1e-9);
    EXPECT_NEAR(optical_axis(h, v).norm(), 1.0, 1e-15);
    EXPECT_LT(optical_axis(h, v).z(), 0.0) << "a camera pitched down looks below the horizon";
  }
}

TEST(Geometry, WrapAngleIsHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_angle(std::numbers::pi), std::numbers::pi);
  EXPECT_DOUBLE_EQ(wrap_angle(-std::numbers::pi), std::numbers::pi);
  EXPECT_NEAR(wrap_angle(3 * std::numbers::pi + 0.1), -std::numbers::pi + 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(-0.3), -0.3, 1e-15);
}

TEST(Geometry, AngleBetweenResolvesTinyAngles) {
  const Vector3 a(0, 0, -1);
  const Vector3 b = Vector3(1e-12, 0, -1).normalized();
  EXPECT_NEAR(angle_between(a, b), 1e-12, 1e-20);
}

TEST(Geometry, AxisAnglesInvertOpticalAxis) {
  for (double h : {-2.0, 0.3, 3.0}) {
    for (double v : {0.2, 1.0, 1.5}) {
      const Vector2 angles = axis_angles(optical_axis(h, v));
      EXPECT_NEAR(angles[0], h, 1e-12);
      EXPECT_NEAR(angles[1], v, 1e-12);
    }
  }
}

TEST(Grid, PaperGridHas672000CellsInSpecOrder) {
  const CellGrid grid(GridSpec{});
  EXPECT_EQ(grid.nx(), 40);
  EXPECT_EQ(grid.ny(), 40);
  EXPECT_EQ(grid.nz(), 4);
  EXPECT_EQ(grid.num_directions(), 105);
  EXPECT_EQ(grid.num_cells(), 672000);
  EXPECT_EQ(grid.position_index(1, 2, 3), (1 * 40 + 2) * 4 + 3);
  const Vector3 center = grid.position_center(grid.position_index(1, 2, 3));
  EXPECT_NEAR(center.x(), -4.0 + 1.5 * 0.2, 1e-12);
  EXPECT_NEAR(center.y(), -4.0 + 2.5 * 0.2, 1e-12);
  EXPECT_NEAR(center.z(), 0.4 + 3.5 * 0.2, 1e-12);
  EXPECT_NEAR(grid.yaw_center(0), -std::numbers::pi + std::numbers::pi / 21, 1e-12);
  EXPECT_NEAR(grid.pitch_center(4), 4.5 * (std::numbers::pi / 2) / 5, 1e-12);
  // Direction b = ih·nv + iv.
  const Vector3 expected = target_direction(grid.yaw_center(3), grid.pitch_center(2));
  EXPECT_LT((grid.direction(3 * 5 + 2) - expected).norm(), 1e-15);
}

TEST(Grid, RejectsSpansThatAreNotWholeCells) {
  GridSpec spec;
  spec.cell_size = 0.3;
  EXPECT_THROW(CellGrid{spec}, std::invalid_argument);
}

TEST(Sensing, IdealViewGivesOne) {
  const SensingParams params;
  const Vector3 q(0.3, -0.2, 0.8);
  const Vector3 d = target_direction(0.4, 1.1);
  const Vector3 p = q + params.distance * d;
  EXPECT_NEAR(sensing_f1(params, p, -d, q, d), 1.0, 1e-15);
  EXPECT_NEAR(sensing_f2(params, q + 5.0 * d, -d, q, d), 1.0, 1e-15) << "f2 has no distance term";
  EXPECT_EQ(sensing_f1(params, q, -d, q, d), 0.0);
}

TEST(Sensing, AnalyticGradientMatchesCentralDifferences) {
  const SensingParams params;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vector3 q(2 * unit(rng), 2 * unit(rng), 0.8 + 0.4 * unit(rng));
    const Vector3 d = target_direction(3.1 * unit(rng), 0.8 + 0.7 * unit(rng));
    // A viewer near the ideal pose so that f1 is not negligible.
    Vector5 pose;
    pose.head<3>() = q + (params.distance + 0.3 * unit(rng)) * d + 0.3 * Vector3(unit(rng), unit(rng), unit(rng));
    const Vector2 ideal = axis_angles(-d);
    pose[3] = ideal[0] + 0.3 * unit(rng);
    pose[4] = std::clamp(ideal[1] + 0.3 * unit(rng), 0.05, 1.57);
    const Vector5 analytic = sensing_f1_gradient(params, pose, q, d);
    if (analytic.norm() < 1e-3) continue;
    Vector5 numeric;
    for (int k = 0; k < 5; ++k) {
      const double eps = 1e-6;
      Vector5 plus = pose, minus = pose;
      plus[k] += eps;
      minus[k] -= eps;
      const auto f = [&](const Vector5& g) {
        return sensing_f1(params, g.head<3>(), optical_axis(g[3], g[4]), q, d);
      };
      numeric[k] = (f(plus) - f(minus)) / (2 * eps);
    }
    EXPECT_LT((analytic - numeric).norm(), 1e-6 * analytic.norm()) << "trial " << trial;
    ++checked;
  }
  EXPECT_GT(checked, 1000);
}

}  // namespace
}  // namespace stealthcov::core
