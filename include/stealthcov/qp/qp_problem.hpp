#pragma once
// Dense strictly convex QP: problem data, solver settings, solution and KKT residuals.
#include <vector>

#include "stealthcov/fwd.hpp"

namespace stealthcov::qp {

// minimise ½ xᵀ H x + gᵀ x   subject to   A_eq x = b_eq,   A_in x ≥ b_in,   l ≤ x ≤ u.
// A block with no rows may keep any column count (a default-constructed 0×0 matrix is fine).
// The bounds (as OSQP's l ≤ x ≤ u or TSID's bound constraints) are not rows: they cost the
// solver O(1) each. Either bound vector may be empty (no bound on that side); an entry of ∓∞ is
// no bound on that variable; a NaN entry, a lower bound of +∞ or an upper one of −∞ is invalid.
struct QpProblem {
  Matrix hessian;      // n×n, symmetric positive definite
  Vector gradient;     // n
  Matrix eq_matrix;    // p×n (p may be 0)
  Vector eq_vector;    // p
  Matrix ineq_matrix;  // q×n (q may be 0)
  Vector ineq_vector;  // q
  Vector lower;        // l: n or empty
  Vector upper;        // u: n or empty

  Index num_variables() const { return gradient.size(); }
  Index num_equalities() const { return eq_vector.size(); }
  Index num_inequalities() const { return ineq_vector.size(); }
};

// Throws std::invalid_argument naming the first block whose size disagrees with num_variables()
// or with its right-hand side.
void check_dimensions(const QpProblem& problem);

// The numbering of inequalities in QpSolution::active_inequalities and in a warm start: row i of
// A_in is i, the lower bound of x_j is q + j, the upper bound of x_j is q + n + j.
inline Index lower_bound_index(const QpProblem& problem, Index j) { return problem.num_inequalities() + j; }
inline Index upper_bound_index(const QpProblem& problem, Index j) {
  return problem.num_inequalities() + problem.num_variables() + j;
}

enum class QpStatus { Optimal, Infeasible, IterationLimit, InvalidInput };
const char* to_string(QpStatus status);

struct QpSettings {
  // Additions plus removals of inequalities; 0 → 3·(n + p + q) + 30.
  int max_iterations = 0;
  // Relative primal tolerance: a row counts as violated (and a redundant equality as
  // inconsistent) when its residual exceeds tolerance · max(‖a_i‖₁‖x‖∞, |b_i|).
  double tolerance = 1e-12;
  // A row is linearly dependent on the active rows when the part of Jᵀa_i outside their span
  // is at most this fraction of ‖Jᵀa_i‖ (J = L⁻ᵀQ, so this is measured in the H⁻¹ metric).
  double dependency_tolerance = 1e-10;
};

// Multipliers follow H x + g = A_eqᵀ eq_multipliers + A_inᵀ ineq_multipliers + lower_multipliers
// − upper_multipliers. The vectors always have sizes n, p, q, n and n, whatever the status; they
// describe an optimum only when status is Optimal.
struct QpSolution {
  QpStatus status = QpStatus::InvalidInput;
  Vector x;
  Vector eq_multipliers;
  Vector ineq_multipliers;   // ≥ 0
  Vector lower_multipliers;  // ≥ 0, of l ≤ x
  Vector upper_multipliers;  // ≥ 0, of x ≤ u
  // Ascending, rows and bounds numbered as lower_bound_index/upper_bound_index say; usable as
  // the next warm start.
  std::vector<Index> active_inequalities;
  int iterations = 0;
  double objective = 0;
};

// Every residual is a ratio of like quantities, so it is dimensionless and unchanged when the
// objective, or a row together with its bound (and multiplier), is scaled. With ∞-norms,
// A bound counts as the row e_jᵀx ≥ l_j or −e_jᵀx ≥ −u_j of A_in with its multiplier, so the
// residuals are those of the same problem with the bounds written as rows.
//   G = max(‖Hx‖, ‖g‖, ‖A_eqᵀλ‖, ‖A_inᵀμ + z_l − z_u‖)   (gradient scale)
//   S_i = max(‖a_i‖₁‖x‖, |b_i|)                        (scale of row i, bounds |a_iᵀx| and |b_i|)
//   stationarity     = ‖Hx + g − A_eqᵀλ − A_inᵀμ − z_l + z_u‖ / G
//   equality         = max_i |a_iᵀx − b_i| / S_i                       over equality rows
//   inequality       = max_i max(0, b_i − a_iᵀx) / S_i                 over inequality rows
//   dual_feasibility = max_i max(0, −μ_i)‖a_i‖ / G
//   complementarity  = max_i (|μ_i|‖a_i‖ / G) · (|a_iᵀx − b_i| / S_i)
// A ratio whose numerator is exactly 0 counts as 0 (e.g. a zero row with b_i = 0).
struct KktResiduals {
  double stationarity = 0;
  double equality = 0;
  double inequality = 0;
  double dual_feasibility = 0;
  double complementarity = 0;

  double max() const;
};

// Throws std::invalid_argument when the problem or the solution vectors have inconsistent sizes
// (an empty bound multiplier vector counts as all zero). Allocates nothing.
KktResiduals kkt_residuals(const QpProblem& problem, const QpSolution& solution);

}  // namespace stealthcov::qp
