#include <gtest/gtest.h>

#include <numbers>
#include <random>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/stealth.hpp"

namespace stealthcov::core {
namespace {

constexpr double kHalfPi = std::numbers::pi / 2.0;

// The E-circle initial state: three drones around (0, 0, 2.2), cameras straight down.
Swarm nadir_swarm() {
  std::vector<Vector5> poses;
  for (int i = 0; i < 3; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / 3.0;
    Vector5 pose;
    pose << std::cos(angle), std::sin(angle), 2.2, wrap_angle(angle), kHalfPi;
    poses.push_back(pose);
  }
  return Swarm::from_poses(poses);
}

Swarm random_swarm(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> yaw(-3.1, 3.1), pitch(0.3, 1.4), xy(-3, 3);
  std::vector<Vector5> poses;
  for (int i = 0; i < n; ++i) {
    Vector5 pose;
    pose << xy(rng), xy(rng), 2.2, yaw(rng), pitch(rng);
    poses.push_back(pose);
  }
  return Swarm::from_poses(poses);
}

TEST(Stealth, AxisJacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(1);
  const Swarm swarm = random_swarm(rng, 4);
  const Matrix jacobian = average_axis_jacobian(swarm, average_pose(swarm));
  for (Index c = 0; c < jacobian.cols(); ++c) {
    Swarm plus = swarm, minus = swarm;
    const Index dof = kDroneDofs * (c / 2) + 3 + c % 2;
    plus.state()[dof] += 1e-6;
    minus.state()[dof] -= 1e-6;
    const Vector3 numeric = (average_pose(plus).axis - average_pose(minus).axis) / 2e-6;
    EXPECT_LT((jacobian.col(c) - numeric).norm(), 1e-8);
  }
}

// Errata E2: at the nadir state the z column of E is zero; deleting the x or the y column leaves
// WᵀW singular, while the rank-revealing basis is exact.
TEST(Stealth, DeletingAColumnIsSingularAtNadirWhileTheSvdBasisIsExact) {
  const Swarm swarm = nadir_swarm();
  const AveragePose average = average_pose(swarm);
  ASSERT_LT(angle_between(average.axis, Vector3(0, 0, -1)), 1e-15);
  const Matrix jacobian = average_axis_jacobian(swarm, average);
  const Matrix e = jacobian.transpose();
  EXPECT_LT(e.col(2).norm(), 1e-15) << "the z column of E vanishes at nadir";

  for (int column : {0, 1}) {
    const DeletedColumnProjector paper = deleted_column_projector(jacobian, column);
    // (WᵀW)⁻¹ loses at least 12 of the 16 digits: whatever projector comes out is rounding.
    EXPECT_GT(paper.gram_condition, 1e12) << "deleting column " << column;
  }

  EXPECT_LT(deleted_column_projector(jacobian, 2).gram_condition, 10.0)
      << "deleting the zero column itself is harmless here";

  const Matrix basis = orientation_basis(jacobian, 1e-9);
  EXPECT_EQ(basis.cols(), 2);
  EXPECT_LT((basis.transpose() * basis - Matrix::Identity(2, 2)).norm(), 1e-14);
  const Matrix projector = Matrix::Identity(6, 6) - basis * basis.transpose();
  EXPECT_LT((projector * e).norm(), 1e-14);
  EXPECT_LT((jacobian * projector).norm(), 1e-14) << "U^θ = A^θ U_c leaves ō unchanged";
}

TEST(Stealth, BasisRankDropsWhenCamerasAreParallelAtNadir) {
  // All cameras straight down with the same yaw: every ∂ō/∂θv is the same vector, rank 1.
  std::vector<Vector5> poses;
  for (int i = 0; i < 3; ++i) poses.push_back((Vector5() << i, 0, 2.2, 0.4, kHalfPi).finished());
  const Swarm swarm = Swarm::from_poses(poses);
  const Matrix basis = orientation_basis(average_axis_jacobian(swarm, average_pose(swarm)), 1e-9);
  EXPECT_EQ(basis.cols(), 1);
}

TEST(Stealth, ExactHumanInputTurnsTheAverageAsTheVirtualCamera) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> rate(-0.15, 0.15);
  for (int trial = 0; trial < 50; ++trial) {
    const Swarm swarm = random_swarm(rng, 2 + trial % 5);
    const AveragePose average = average_pose(swarm);
    const VirtualDrone virtual_drone = VirtualDrone::from_average(average);
    const Matrix jacobian = average_axis_jacobian(swarm, average);
    const Vector2 omega(rate(rng), rate(rng));
    const Vector mapped = exact_angular_human_input(jacobian, virtual_drone, omega, 1e-9);
    const Vector3 wanted = optical_axis_jacobian(virtual_drone.yaw, virtual_drone.pitch) * omega;
    EXPECT_LT((jacobian * mapped - wanted).norm(), 1e-13 * (1.0 + wanted.norm()));
    // It is the least change to the uniform command.
    const Vector uniform = omega.replicate(swarm.size(), 1);
    EXPECT_LT((truncated_pseudo_inverse(jacobian, 1e-9) * jacobian * (mapped - uniform) -
               (mapped - uniform)).norm(), 1e-12);
  }
}

TEST(Stealth, ExactHumanInputIsUniformForParallelCameras) {
  std::vector<Vector5> poses;
  for (int i = 0; i < 3; ++i) poses.push_back((Vector5() << i, -i, 2.2, 0.7, 0.9).finished());
  const Swarm swarm = Swarm::from_poses(poses);
  const AveragePose average = average_pose(swarm);
  const Vector2 omega(0.1, -0.05);
  const Vector mapped = exact_angular_human_input(average_axis_jacobian(swarm, average),
                                                  VirtualDrone::from_average(average), omega, 1e-9);
  EXPECT_LT((mapped - omega.replicate(3, 1)).norm(), 1e-14);
}

TEST(Stealth, RestorationReturnsTheAverageAxisToTheTarget) {
  std::mt19937_64 rng(6);
  for (int trial = 0; trial < 30; ++trial) {
    Swarm swarm = random_swarm(rng, 3);
    const Vector3 target = average_pose(swarm).axis;
    for (Index i = 0; i < 3; ++i) {
      swarm.state()[5 * i + 3] += 1e-4 * (i + 1);
      swarm.state()[5 * i + 4] -= 2e-4 * i;
    }
    ASSERT_GT(angle_between(average_pose(swarm).axis, target), 1e-5);
    const double residual = restore_average_axis(swarm, target, 0.1, kHalfPi, 3, 1e-9);
    EXPECT_LT(residual, 1e-14);
  }
}

TEST(Stealth, RestorationKeepsPitchInsideItsLimits) {
  std::vector<Vector5> poses = {(Vector5() << 0, 0, 2.2, 0.0, kHalfPi).finished(),
                                (Vector5() << 1, 0, 2.2, 2.0, 1.0).finished(),
                                (Vector5() << 0, 1, 2.2, -2.0, 1.2).finished()};
  Swarm swarm = Swarm::from_poses(poses);
  // A target that asks every camera to pitch further down: drone 0 is at the limit already.
  const Vector3 target = (average_pose(swarm).axis + Vector3(0, 0, -1e-3)).normalized();
  restore_average_axis(swarm, target, 0.1, kHalfPi, 3, 1e-9);
  for (Index i = 0; i < 3; ++i) {
    EXPECT_LE(swarm.pitch(i), kHalfPi);
    EXPECT_GE(swarm.pitch(i), 0.1);
  }
}

// Far from the target (a large dt) or where a pitch at its limit is left out and the Jacobian is
// nearly singular, a full Gauss–Newton step can overshoot by radians; the restoration takes only
// steps that bring ō closer, so it never leaves a larger gap than it found.
TEST(Stealth, RestorationNeverWidensTheGap) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 3000; ++trial) {
    const int n = 2 + trial % 7;
    const double pitch_min = unit(rng) < 0.5 ? 0.1 : 0.1 + 0.6 * unit(rng);
    const double pitch_max = unit(rng) < 0.5 ? kHalfPi : pitch_min + 0.05 + (kHalfPi - pitch_min - 0.05) * unit(rng);
    std::vector<Vector5> poses;
    for (int i = 0; i < n; ++i) {
      const double at = unit(rng);
      const double pitch = at < 0.3 ? pitch_min : at < 0.6 ? pitch_max : pitch_min + (pitch_max - pitch_min) * unit(rng);
      poses.push_back((Vector5() << 0, 0, 2.2, wrap_angle(6.3 * unit(rng)), pitch).finished());
    }
    Swarm swarm = Swarm::from_poses(poses);
    const AveragePose average = average_pose(swarm);
    if (average.degenerate) continue;
    // A target up to 0.2 rad away: what an Euler step of dt = 1 at 0.15 rad/s and more leaves.
    const Vector3 tilt = Vector3(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5).normalized();
    const Vector3 target = (average.axis + 0.2 * unit(rng) * tilt).normalized();
    const double gap = angle_between(average.axis, target);

    Swarm full_step = swarm;
    const double after_one_full_step = restore_average_axis(full_step, target, pitch_min, pitch_max, 1, 1e-9);
    const double residual = restore_average_axis(swarm, target, pitch_min, pitch_max, 3, 1e-9);
    ASSERT_LE(residual, gap) << "trial " << trial;
    ASSERT_LE(after_one_full_step, gap) << "trial " << trial;
    for (Index i = 0; i < n; ++i) {
      ASSERT_GE(swarm.pitch(i), pitch_min) << "trial " << trial;
      ASSERT_LE(swarm.pitch(i), pitch_max) << "trial " << trial;
    }
  }
}

}  // namespace
}  // namespace stealthcov::core
