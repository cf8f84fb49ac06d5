#pragma once
// Goldfarb–Idnani dual active-set solver for dense strictly convex QPs (Goldfarb & Idnani 1983,
// "A numerically stable dual method for solving strictly convex quadratic programs").
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "stealthcov/fwd.hpp"
#include "stealthcov/qp/qp_problem.hpp"

namespace stealthcov::qp {

// Keeps H = LLᵀ and the active normals N factorised as J = L⁻ᵀQ with JᵀN = [R; 0], updated by
// Givens rotations. Equalities are active before the first iteration and never dropped; every
// full step recomputes x and the multipliers from the factorisation, so rounding does not
// accumulate. All workspaces are members: repeated solves of one size allocate nothing (with the
// overload that fills a QpSolution, which reuses its vectors too). One solver per thread.
class GoldfarbIdnaniSolver {
 public:
  // Throws std::invalid_argument for a negative max_iterations or a tolerance that is not
  // positive and finite.
  explicit GoldfarbIdnaniSolver(QpSettings settings = {});

  // warm_start: indices of inequalities to try to make active first (e.g. last step's active set);
  // a bad or stale warm start never changes the answer, only the iteration count. Out-of-range
  // and repeated indices are ignored.
  QpSolution solve(const QpProblem& problem, const std::vector<Index>& warm_start = {});
  void solve(const QpProblem& problem, const std::vector<Index>& warm_start, QpSolution& solution);

  // Sizes every workspace for problems of n variables, p equalities, q rows of A_in and
  // num_bounds finite bounds, so that even the first solve of that size allocates nothing.
  void reserve(Index n, Index p, Index q, Index num_bounds);

  const QpSettings& settings() const { return settings_; }

 private:
  using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  void resize(Index n, Index p, Index q, Index num_bounds);
  bool factorize_hessian(const Matrix& hessian);
  bool load_constraints(const QpProblem& problem);
  void load_bounds(const QpProblem& problem);
  void find_redundant_equalities();
  void make_active_set(const std::vector<Index>& warm_start);
  void add_equality(Index k);
  void restore_dual_feasibility();
  QpStatus iterate(int max_iterations);

  bool is_inequality_at(Index position) const {
    return active_[static_cast<std::size_t>(position)] >= num_eq_;
  }
  double row_dot_x(Index k) const;
  double row_scale(Index k) const;
  void project_normal(Index k);
  bool normal_is_dependent() const;
  void add_constraint(Index k);
  void drop_constraint(Index position);
  void rotate_columns(Index i, Index j, double c, double s);
  void compute_primal_dual();
  void compute_residuals();
  Index most_violated_inequality();
  void write_solution(QpStatus status, const QpProblem& problem, QpSolution& solution);

  QpSettings settings_;

  Index n_ = 0;
  Index num_eq_ = 0;
  Index num_in_ = 0;      // rows of A_in
  Index num_bounds_ = 0;  // finite bounds
  Index num_rows_ = 0;    // p + q + num_bounds_
  // Bound constraint k = p + q + b is public inequality bound_public_[b] (lower_bound_index or
  // upper_bound_index); bound_constraint_[public − q] is k, or −1 for an infinite bound.
  std::vector<Index> bound_public_;
  std::vector<Index> bound_constraint_;
  bool diagonal_hessian_ = false;
  Eigen::LLT<Matrix> llt_;

  // Constraint k < p is equality row k, p ≤ k < p + q is inequality row k − p, and the finite
  // bounds follow as rows ±e_jᵀx ≥ ±bound_j of one entry each. A row with at most n/4 nonzeros
  // (a bound, a per-drone row) is kept as a list of entries, so that its products cost
  // O(nonzeros) instead of O(n); the other rows are copied row-major.
  RowMajorMatrix dense_rows_;  // row k set only when dense_row_[k]
  std::vector<char> dense_row_;
  std::vector<Index> row_nonzeros_;
  Vector nonzero_count_;
  std::vector<Index> row_start_;  // sparse row k: entries row_start_[k] … row_start_[k + 1] − 1
  std::vector<Index> row_fill_;
  std::vector<Index> entry_col_;
  std::vector<double> entry_value_;
  Vector rhs_;
  Vector norm1_;
  Vector norm2_;

  Matrix j_;           // J = L⁻ᵀQ
  Matrix r_;           // leading |active|×|active| block upper triangular
  Vector jt_g_;        // Jᵀg, rotated along with J
  Vector d_;           // Jᵀa for the row being added
  Vector z_;           // primal step direction
  Vector r_step_;      // R⁻¹d₁: change of the active multipliers per unit step
  Vector y_;           // x in J coordinates
  Vector x_;
  Vector u_;           // multipliers of the active constraints, in active-set order
  Vector residuals_;   // a_kᵀx − b_k for every row
  Matrix eq_basis_;    // orthonormal basis of the independent J₀ᵀa_k, k < p
  Vector eq_coeff_;
  std::vector<Index> active_;
  std::vector<char> is_active_;
  std::vector<Index> redundant_eq_;
  double x_scale_ = 0;  // ‖x‖∞ at the last compute_residuals()
  int iterations_ = 0;
};

}  // namespace stealthcov::qp
