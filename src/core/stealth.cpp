#include "stealthcov/core/stealth.hpp"

#include <limits>

#include <Eigen/LU>

#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

Index numerical_rank(const Vector& singular_values, double rank_tolerance) {
  if (singular_values.size() == 0 || !(singular_values[0] > 0.0)) return 0;
  Index rank = 0;
  while (rank < singular_values.size() &&
         singular_values[rank] > rank_tolerance * singular_values[0]) {
    ++rank;
  }
  return rank;
}

}  // namespace

TruncatedSvd::TruncatedSvd(Index rows, Index cols)
    : svd_(rows, cols, Eigen::ComputeThinU | Eigen::ComputeThinV) {}

void TruncatedSvd::compute(const Matrix& a, double rank_tolerance) {
  svd_.compute(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  rank_ = numerical_rank(svd_.singularValues(), rank_tolerance);
}

// V_r Σ_r⁻¹ U_rᵀ entry by entry: a product of the scaled blocks would evaluate into temporaries.
void TruncatedSvd::pseudo_inverse(Matrix& out) const {
  const Matrix& u = svd_.matrixU();
  const Matrix& v = svd_.matrixV();
  const Vector& sigma = svd_.singularValues();
  out.resize(v.rows(), u.rows());
  for (Index col = 0; col < u.rows(); ++col) {
    for (Index row = 0; row < v.rows(); ++row) {
      double sum = 0.0;
      for (Index k = 0; k < rank_; ++k) sum += v(row, k) * (1.0 / sigma[k]) * u(col, k);
      out(row, col) = sum;
    }
  }
}

Matrix orientation_basis(const Matrix& axis_jacobian, double rank_tolerance) {
  const Matrix e = axis_jacobian.transpose();
  TruncatedSvd svd(e.rows(), e.cols());
  svd.compute(e, rank_tolerance);
  return svd.range_basis();
}

DeletedColumnProjector deleted_column_projector(const Matrix& axis_jacobian, int deleted_column) {
  const Matrix e = axis_jacobian.transpose();
  Matrix w(e.rows(), 2);
  for (int column = 0, kept = 0; column < 3; ++column) {
    if (column != deleted_column) w.col(kept++) = e.col(column);
  }
  const Matrix gram = w.transpose() * w;
  Eigen::JacobiSVD<Matrix> gram_svd(gram);
  const Vector& sv = gram_svd.singularValues();
  DeletedColumnProjector result;
  result.gram_condition =
      sv[1] > 0.0 ? sv[0] / sv[1] : std::numeric_limits<double>::infinity();
  result.projector = Matrix::Identity(e.rows(), e.rows()) - w * gram.inverse() * w.transpose();
  return result;
}

Matrix truncated_pseudo_inverse(const Matrix& a, double rank_tolerance) {
  TruncatedSvd svd(a.rows(), a.cols());
  svd.compute(a, rank_tolerance);
  Matrix inverse;
  svd.pseudo_inverse(inverse);
  return inverse;
}

VirtualDrone VirtualDrone::from_average(const AveragePose& average) {
  const Vector2 angles = axis_angles(average.axis);
  return {average.position, angles[0], angles[1]};
}

Vector3 VirtualDrone::axis() const { return optical_axis(yaw, pitch); }

Vector exact_angular_human_input(const Matrix& axis_jacobian, const VirtualDrone& virtual_drone,
                                 const Vector2& angular_rate, double rank_tolerance) {
  Vector mapped(axis_jacobian.cols());
  exact_angular_human_input(axis_jacobian, truncated_pseudo_inverse(axis_jacobian, rank_tolerance),
                            virtual_drone, angular_rate, mapped);
  return mapped;
}

void exact_angular_human_input(const Matrix& axis_jacobian, const Matrix& jacobian_pseudo_inverse,
                               const VirtualDrone& virtual_drone, const Vector2& angular_rate,
                               RefVector out) {
  const Index n = axis_jacobian.cols() / 2;
  for (Index i = 0; i < n; ++i) out.segment<2>(2 * i) = angular_rate;  // 1ₙ⊗ω
  const Vector3 wanted = optical_axis_jacobian(virtual_drone.yaw, virtual_drone.pitch) * angular_rate;
  const Vector3 achieved = axis_jacobian * out;
  out.noalias() += jacobian_pseudo_inverse * (wanted - achieved);
}

RestorationWorkspace::RestorationWorkspace(Index num_drones)
    : jacobian(3, 2 * num_drones),
      svd(3, 2 * num_drones),
      pseudo_inverse(2 * num_drones, 3),
      correction(2 * num_drones),
      accepted_state(kDroneDofs * num_drones) {}

double restore_average_axis(Swarm& swarm, const Vector3& target_axis, double pitch_min,
                            double pitch_max, int iterations, double rank_tolerance) {
  RestorationWorkspace workspace(swarm.size());
  return restore_average_axis(swarm, target_axis, pitch_min, pitch_max, iterations, rank_tolerance,
                              workspace);
}

double restore_average_axis(Swarm& swarm, const Vector3& target_axis, double pitch_min,
                            double pitch_max, int iterations, double rank_tolerance,
                            RestorationWorkspace& workspace) {
  // A Gauss–Newton step is a linearisation: far from the target (large dt), or where a pitch left
  // out makes the Jacobian nearly singular, the full step can overshoot by radians. Each step is
  // therefore halved until it brings ō closer to the target, and none is taken that does not:
  // the restoration never leaves a larger gap than it found.
  constexpr int kMaxHalvings = 10;
  const Index n = swarm.size();
  Matrix& jacobian = workspace.jacobian;
  Vector& correction = workspace.correction;
  Vector& g = swarm.state();
  AveragePose average = average_pose(swarm);
  if (average.degenerate) return std::numeric_limits<double>::infinity();
  double gap = angle_between(average.axis, target_axis);
  for (int iteration = 0; iteration < iterations && gap > 0.0; ++iteration) {
    const Vector3 error = target_axis - average.axis;
    average_axis_jacobian(swarm, average, jacobian);
    // Leave out the pitch of any drone the correction would push past a limit, and solve again.
    for (Index attempt = 0; attempt <= n; ++attempt) {
      workspace.svd.compute(jacobian, rank_tolerance);
      workspace.svd.pseudo_inverse(workspace.pseudo_inverse);
      correction.noalias() = workspace.pseudo_inverse * error;
      bool clipped = false;
      for (Index i = 0; i < n; ++i) {
        const double pitch = swarm.pitch(i) + correction[2 * i + 1];
        if ((pitch < pitch_min || pitch > pitch_max) && !jacobian.col(2 * i + 1).isZero()) {
          jacobian.col(2 * i + 1).setZero();
          clipped = true;
        }
      }
      if (!clipped) break;
    }
    for (Index i = 0; i < n; ++i) {
      if (jacobian.col(2 * i + 1).isZero()) correction[2 * i + 1] = 0.0;
    }
    workspace.accepted_state = g;
    bool improved = false;
    double fraction = 1.0;
    for (int halving = 0; halving <= kMaxHalvings && !improved; ++halving, fraction *= 0.5) {
      for (Index i = 0; i < n; ++i) {
        g[kDroneDofs * i + 3] = wrap_angle(workspace.accepted_state[kDroneDofs * i + 3] + fraction * correction[2 * i]);
        g[kDroneDofs * i + 4] = workspace.accepted_state[kDroneDofs * i + 4] + fraction * correction[2 * i + 1];
      }
      const AveragePose trial = average_pose(swarm);
      const double trial_gap = trial.degenerate ? std::numeric_limits<double>::infinity()
                                                : angle_between(trial.axis, target_axis);
      if (trial_gap < gap) {
        improved = true;
        average = trial;
        gap = trial_gap;
      }
    }
    if (!improved) {
      g = workspace.accepted_state;
      break;
    }
  }
  return gap;
}

}  // namespace stealthcov::core
