#pragma once
// The collective state G ∈ R^{5n} (drone-major: x, y, z, θh, θv) and the average pose ḡ.
#include "stealthcov/fwd.hpp"

namespace stealthcov::core {

inline constexpr int kDroneDofs = 5;

class Swarm {
 public:
  Swarm() = default;
  explicit Swarm(Vector state) : state_(std::move(state)) {}
  static Swarm from_poses(const std::vector<Vector5>& poses);

  Index size() const { return state_.size() / kDroneDofs; }
  const Vector& state() const { return state_; }
  Vector& state() { return state_; }

  Vector5 pose(Index i) const { return state_.segment<kDroneDofs>(kDroneDofs * i); }
  Vector3 position(Index i) const { return state_.segment<3>(kDroneDofs * i); }
  double yaw(Index i) const { return state_[kDroneDofs * i + 3]; }
  double pitch(Index i) const { return state_[kDroneDofs * i + 4]; }
  Vector3 axis(Index i) const;

 private:
  Vector state_;
};

// ḡ of SPEC section 3: p̄ = mean position, ō = s/‖s‖ with s = Σ o(θ_i).
struct AveragePose {
  Vector3 position = Vector3::Zero();
  Vector3 axis = Vector3::UnitX();  // meaningful only when !degenerate
  double axis_sum_norm = 0.0;       // ‖s‖
  bool degenerate = false;          // ‖s‖ < 1e−6: the cameras cancel out
};

inline constexpr double kDegenerateAxisSum = 1e-6;

AveragePose average_pose(const Swarm& swarm);

// ∂ō/∂θ ∈ R^{3×2n}: block i is (I − ōōᵀ)/‖s‖ · ∂o/∂θ_i. Requires a non-degenerate average.
Matrix average_axis_jacobian(const Swarm& swarm, const AveragePose& average);
// The same into `jacobian`, which allocates nothing once it is 3×2n.
void average_axis_jacobian(const Swarm& swarm, const AveragePose& average, Matrix& jacobian);

}  // namespace stealthcov::core
