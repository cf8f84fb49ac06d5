#pragma once
// Stealth (SPEC sections 6–7): the orientation nullspace basis, the exact mapping of the human
// command, the restoration step, and the virtual drone the operator steers.
#include <Eigen/SVD>

#include "stealthcov/core/swarm.hpp"
#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

enum class StealthMode {
  Off,    // baseline coverage: the average drifts
  Paper,  // U_a in the nullspace, Euler steps (orientation stealthy to first order)
  Exact,  // mapped human command + restoration: ḡ follows the virtual drone to rounding
};

enum class OrientationBasis {
  Svd,           // orthonormal basis of range(E) at its numerical rank (default)
  DeleteColumn,  // the paper's W = E without one column (errata E2; a demonstration only)
};

// The mode is no parameter: each run takes it as an argument (SimulationConfig::mode, compute()).
struct StealthParams {
  OrientationBasis basis = OrientationBasis::Svd;
  int deleted_column = 0;          // for DeleteColumn: 0, 1 or 2 (x, y, z)
  double rank_tolerance = 1e-9;    // singular values below tolerance·σ_max count as zero
  double penalty_weight = 1e6;     // w_t when the stealth equalities are relaxed
  double command_weight = 1e6;     // w_h of ‖u_h' − u_h‖² when the command cannot be followed
  int restoration_iterations = 3;
};

// A thin SVD cut at the numerical rank (singular values below rank_tolerance·σ_max count as
// zero), sized once for rows×cols: compute() then allocates nothing.
class TruncatedSvd {
 public:
  TruncatedSvd(Index rows, Index cols);

  void compute(const Matrix& a, double rank_tolerance);
  Index rank() const { return rank_; }
  // Orthonormal basis of range(a): the first rank() left singular vectors.
  auto range_basis() const { return svd_.matrixU().leftCols(rank_); }
  // The Moore–Penrose pseudo-inverse cut at the rank, into `out` (cols×rows).
  void pseudo_inverse(Matrix& out) const;

 private:
  Eigen::JacobiSVD<Matrix> svd_;
  Index rank_ = 0;
};

// Orthonormal basis Q (2n×r, r ≤ 2) of range(E), E = (∂ō/∂θ)ᵀ.
Matrix orientation_basis(const Matrix& axis_jacobian, double rank_tolerance);

// The paper's projector A^θ = I − W(WᵀW)⁻¹Wᵀ with W = E minus column `deleted_column`, and the
// condition number of WᵀW. At the nadir state the projector is not finite or not a projector.
struct DeletedColumnProjector {
  Matrix projector;
  double gram_condition = 0.0;
};
DeletedColumnProjector deleted_column_projector(const Matrix& axis_jacobian, int deleted_column);

// Moore–Penrose pseudo-inverse cut at the numerical rank.
Matrix truncated_pseudo_inverse(const Matrix& a, double rank_tolerance);

// The virtual drone: integrated with the human command alone.
struct VirtualDrone {
  Vector3 position = Vector3::Zero();
  double yaw = 0.0;
  double pitch = 0.0;

  static VirtualDrone from_average(const AveragePose& average);
  Vector3 axis() const;
};

// U_h*^θ of `exact` mode: 1ₙ⊗ω plus the least change that makes ō turn as o(θ̄) does,
// (∂ō/∂θ) U_h*^θ = (∂o/∂θ̄) ω. Returns the 2n angular components (θh, θv per drone).
Vector exact_angular_human_input(const Matrix& axis_jacobian, const VirtualDrone& virtual_drone,
                                 const Vector2& angular_rate, double rank_tolerance);
// The same with pinv(∂ō/∂θ) (cut at the numerical rank) given, into `out` (2n): allocates nothing.
void exact_angular_human_input(const Matrix& axis_jacobian, const Matrix& jacobian_pseudo_inverse,
                               const VirtualDrone& virtual_drone, const Vector2& angular_rate,
                               RefVector out);

// Gauss–Newton θ += pinv(∂ō/∂θ)(target − ō), at most `iterations` times; drones whose pitch the
// correction would push outside [pitch_min, pitch_max] are left out of the step, and a step is
// halved until it brings ō closer to the target (none is taken that does not), so the remaining
// angle between ō and target, which it returns, is never larger than the one it started from.
double restore_average_axis(Swarm& swarm, const Vector3& target_axis, double pitch_min,
                            double pitch_max, int iterations, double rank_tolerance);

// The buffers of the restoration for one swarm size, so that it allocates nothing per step.
struct RestorationWorkspace {
  explicit RestorationWorkspace(Index num_drones);
  Matrix jacobian;        // 3×2n
  TruncatedSvd svd;       // of the jacobian
  Matrix pseudo_inverse;  // 2n×3
  Vector correction;      // 2n
  Vector accepted_state;  // 5n: the swarm before a trial step
};
double restore_average_axis(Swarm& swarm, const Vector3& target_axis, double pitch_min,
                            double pitch_max, int iterations, double rank_tolerance,
                            RestorationWorkspace& workspace);

}  // namespace stealthcov::core
