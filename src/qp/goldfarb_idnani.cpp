#include "stealthcov/qp/goldfarb_idnani.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

namespace stealthcov::qp {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();
// Relative asymmetry of H accepted as rounding.
constexpr double kSymmetryTolerance = 1e-10;

}  // namespace

GoldfarbIdnaniSolver::GoldfarbIdnaniSolver(QpSettings settings) : settings_(settings) {
  if (settings_.max_iterations < 0) {
    throw std::invalid_argument("QpSettings: max_iterations must be >= 0");
  }
  if (!(settings_.tolerance > 0) || !std::isfinite(settings_.tolerance)) {
    throw std::invalid_argument("QpSettings: tolerance must be positive and finite");
  }
  if (!(settings_.dependency_tolerance > 0) || !std::isfinite(settings_.dependency_tolerance)) {
    throw std::invalid_argument("QpSettings: dependency_tolerance must be positive and finite");
  }
}

QpSolution GoldfarbIdnaniSolver::solve(const QpProblem& problem,
                                       const std::vector<Index>& warm_start) {
  QpSolution solution;
  solve(problem, warm_start, solution);
  return solution;
}

namespace {

// Finite bounds, or −1 when one is NaN, a lower bound is +∞ or an upper one −∞.
Index count_bounds(const QpProblem& problem) {
  Index count = 0;
  for (Index j = 0; j < problem.lower.size(); ++j) {
    const double l = problem.lower[j];
    if (std::isnan(l) || l == kInfinity) return -1;
    count += l != -kInfinity;
  }
  for (Index j = 0; j < problem.upper.size(); ++j) {
    const double u = problem.upper[j];
    if (std::isnan(u) || u == -kInfinity) return -1;
    count += u != kInfinity;
  }
  return count;
}

}  // namespace

void GoldfarbIdnaniSolver::solve(const QpProblem& problem, const std::vector<Index>& warm_start,
                                 QpSolution& solution) {
  check_dimensions(problem);
  const Index num_bounds = count_bounds(problem);
  resize(problem.num_variables(), problem.num_equalities(), problem.num_inequalities(),
         std::max<Index>(num_bounds, 0));
  if (num_bounds < 0 || !load_constraints(problem) || !problem.gradient.allFinite() ||
      !problem.hessian.allFinite() || !factorize_hessian(problem.hessian)) {
    x_.setZero();
    write_solution(QpStatus::InvalidInput, problem, solution);
    return;
  }
  if (diagonal_hessian_) {
    jt_g_ = j_.diagonal().cwiseProduct(problem.gradient);
  } else {
    jt_g_.noalias() = j_.transpose() * problem.gradient;
  }
  make_active_set(warm_start);

  compute_residuals();
  for (const Index k : redundant_eq_) {
    if (std::abs(residuals_[k]) > settings_.tolerance * row_scale(k)) {
      write_solution(QpStatus::Infeasible, problem, solution);
      return;
    }
  }
  const int max_iterations = settings_.max_iterations > 0
                                 ? settings_.max_iterations
                                 : static_cast<int>(3 * (n_ + num_rows_) + 30);
  write_solution(iterate(max_iterations), problem, solution);
}

void GoldfarbIdnaniSolver::reserve(Index n, Index p, Index q, Index num_bounds) {
  resize(n, p, q, num_bounds);
  // Factoring the identity sizes the factor's storage here, so that solving allocates nothing;
  // assigning a fresh LLT(n) instead would copy its never-set ComputationInfo (UBSan rejects it).
  if (llt_.matrixLLT().rows() != n) llt_.compute(Matrix::Identity(n, n));
}

void GoldfarbIdnaniSolver::resize(Index n, Index p, Index q, Index num_bounds) {
  n_ = n;
  num_eq_ = p;
  num_in_ = q;
  num_bounds_ = num_bounds;
  num_rows_ = p + q + num_bounds;
  const Index m = num_rows_;
  bound_public_.resize(static_cast<std::size_t>(num_bounds));
  bound_constraint_.assign(static_cast<std::size_t>(2 * n), -1);
  dense_rows_.resize(p + q, n);  // the bounds are never dense
  dense_row_.resize(static_cast<std::size_t>(m));
  row_nonzeros_.resize(static_cast<std::size_t>(m));
  row_start_.resize(static_cast<std::size_t>(m) + 1);
  row_fill_.resize(static_cast<std::size_t>(m));
  rhs_.resize(m);
  norm1_.resize(m);
  norm2_.resize(m);
  nonzero_count_.resize(m);
  residuals_.resize(m);
  is_active_.assign(static_cast<std::size_t>(m), 0);
  j_.resize(n, n);
  r_.resize(n, n);
  jt_g_.resize(n);
  d_.resize(n);
  z_.resize(n);
  r_step_.resize(n);
  y_.resize(n);
  x_.resize(n);
  u_.resize(n);
  active_.clear();
  active_.reserve(static_cast<std::size_t>(n));
  redundant_eq_.clear();
  redundant_eq_.reserve(static_cast<std::size_t>(p));
  // The most sparse entries there can be, so that a later solve of this size never reallocates.
  entry_col_.reserve(static_cast<std::size_t>((p + q) * (n / 4) + num_bounds));
  entry_value_.reserve(entry_col_.capacity());
  eq_basis_.resize(n, p);
  eq_coeff_.resize(p);
  iterations_ = 0;
}

// J₀ = L⁻ᵀ; for a diagonal H that is diag(1/√hᵢᵢ) and no factorisation is needed.
bool GoldfarbIdnaniSolver::factorize_hessian(const Matrix& hessian) {
  if (n_ == 0) {
    diagonal_hessian_ = true;
    return true;
  }
  const double max_diagonal = hessian.diagonal().maxCoeff();
  if (!(max_diagonal > 0)) return false;
  diagonal_hessian_ = true;
  for (Index col = 0; col < n_ && diagonal_hessian_; ++col) {
    for (Index row = 0; row < n_; ++row) {
      if (row != col && hessian(row, col) != 0.0) {
        diagonal_hessian_ = false;
        break;
      }
    }
  }
  if (diagonal_hessian_) {
    if (!(hessian.diagonal().minCoeff() > kEpsilon * max_diagonal)) return false;
    j_.setZero();
    j_.diagonal() = hessian.diagonal().cwiseSqrt().cwiseInverse();
    return true;
  }
  const double max_abs = hessian.cwiseAbs().maxCoeff();
  if ((hessian - hessian.transpose()).cwiseAbs().maxCoeff() > kSymmetryTolerance * max_abs) {
    return false;
  }
  llt_.compute(hessian);
  if (llt_.info() != Eigen::Success) return false;
  const auto l_diagonal = llt_.matrixLLT().diagonal();
  if (!(l_diagonal.minCoeff() > 0) ||
      !(l_diagonal.cwiseAbs2().minCoeff() > kEpsilon * max_diagonal)) {
    return false;
  }
  j_.setIdentity();
  llt_.matrixU().solveInPlace(j_);
  return true;
}

// Column-major passes over the constraint matrices: counts and norms, then the sparse entries;
// dense rows are copied row-major.
bool GoldfarbIdnaniSolver::load_constraints(const QpProblem& problem) {
  if (num_eq_ > 0) rhs_.head(num_eq_) = problem.eq_vector;
  if (num_in_ > 0) rhs_.segment(num_eq_, num_in_) = problem.ineq_vector;
  norm1_.setZero();
  norm2_.setZero();
  nonzero_count_.setZero();
  const auto blocks = {std::pair<const Matrix*, Index>{&problem.eq_matrix, 0},
                       std::pair<const Matrix*, Index>{&problem.ineq_matrix, num_eq_}};
  for (const auto& [matrix, offset] : blocks) {
    const Index rows = matrix->rows();
    if (rows == 0) continue;
    double* norm1 = norm1_.data() + offset;
    double* norm2 = norm2_.data() + offset;
    double* count = nonzero_count_.data() + offset;  // doubles, so that the loop vectorises
    for (Index col = 0; col < n_; ++col) {
      const double* column = matrix->col(col).data();
      for (Index row = 0; row < rows; ++row) {
        const double value = column[row];
        norm1[row] += std::abs(value);
        norm2[row] += value * value;
        count[row] += value != 0.0 ? 1.0 : 0.0;
      }
    }
  }
  // A NaN or Inf entry makes its row's 1-norm non-finite (so would a 1-norm beyond 1e308).
  const Index general_rows = num_eq_ + num_in_;
  if (!norm1_.head(general_rows).allFinite() || !rhs_.head(general_rows).allFinite()) return false;
  norm2_ = norm2_.cwiseSqrt();
  for (std::size_t k = 0; k < static_cast<std::size_t>(general_rows); ++k) {
    row_nonzeros_[k] = static_cast<Index>(nonzero_count_[static_cast<Index>(k)]);
  }

  Index entries = 0;
  for (std::size_t k = 0; k < static_cast<std::size_t>(general_rows); ++k) {
    dense_row_[k] = row_nonzeros_[k] > n_ / 4;
    row_start_[k] = entries;
    row_fill_[k] = entries;
    if (!dense_row_[k]) entries += row_nonzeros_[k];
  }
  for (Index k = general_rows; k < num_rows_; ++k) {  // the bounds, one entry each
    const auto slot = static_cast<std::size_t>(k);
    dense_row_[slot] = 0;
    row_nonzeros_[slot] = 1;
    row_start_[slot] = entries;
    row_fill_[slot] = entries++;
  }
  row_start_.back() = entries;
  entry_col_.resize(static_cast<std::size_t>(entries));
  entry_value_.resize(static_cast<std::size_t>(entries));
  for (const auto& [matrix, offset] : blocks) {
    for (Index row = 0; row < matrix->rows(); ++row) {
      if (dense_row_[static_cast<std::size_t>(offset + row)]) {
        dense_rows_.row(offset + row) = matrix->row(row);
      }
    }
    constexpr Index kChunk = 8;
    for (Index col = 0; col < n_ && matrix->rows() > 0; ++col) {
      const auto column = matrix->col(col);
      for (Index chunk = 0; chunk < matrix->rows(); chunk += kChunk) {
        const Index length = std::min(kChunk, matrix->rows() - chunk);
        if (column.segment(chunk, length).cwiseAbs().sum() == 0.0) continue;  // mostly zeros
        for (Index row = chunk; row < chunk + length; ++row) {
          const auto slot = static_cast<std::size_t>(offset + row);
          if (column[row] == 0.0 || dense_row_[slot]) continue;
          const auto entry = static_cast<std::size_t>(row_fill_[slot]++);
          entry_col_[entry] = col;
          entry_value_[entry] = column[row];
        }
      }
    }
  }
  load_bounds(problem);
  return true;
}

// Lower bounds first, then upper ones, each in variable order; only the finite ones.
void GoldfarbIdnaniSolver::load_bounds(const QpProblem& problem) {
  Index k = num_eq_ + num_in_;
  for (const bool upper : {false, true}) {
    const Vector& bound = upper ? problem.upper : problem.lower;
    const double sign = upper ? -1.0 : 1.0;
    for (Index j = 0; j < bound.size(); ++j) {
      if (std::isinf(bound[j])) continue;
      const auto slot = static_cast<std::size_t>(k);
      const auto entry = static_cast<std::size_t>(row_fill_[slot]++);
      entry_col_[entry] = j;
      entry_value_[entry] = sign;
      rhs_[k] = sign * bound[j];
      norm1_[k] = 1.0;
      norm2_[k] = 1.0;
      const Index public_index = upper ? upper_bound_index(problem, j) : lower_bound_index(problem, j);
      bound_public_[static_cast<std::size_t>(k - num_eq_ - num_in_)] = public_index;
      bound_constraint_[static_cast<std::size_t>(public_index - num_in_)] = k;
      ++k;
    }
  }
}

// An equality is redundant when J₀ᵀa_k lies in the span of the earlier independent ones: the
// test add_constraint would make, done apart so that the equalities need not be factorised first.
void GoldfarbIdnaniSolver::find_redundant_equalities() {
  Index rank = 0;
  for (Index k = 0; k < num_eq_; ++k) {
    project_normal(k);
    const double norm = d_.norm();
    const auto basis = eq_basis_.leftCols(rank);
    auto coeff = eq_coeff_.head(rank);
    for (int pass = 0; pass < 2; ++pass) {  // twice is enough for Gram–Schmidt
      coeff.noalias() = basis.transpose() * d_;
      d_.noalias() -= basis * coeff;
    }
    const double free_norm = d_.norm();
    if (free_norm <= settings_.dependency_tolerance * norm) {
      redundant_eq_.push_back(k);
    } else {
      eq_basis_.col(rank++) = d_ / free_norm;
    }
  }
}

// The warm-start inequalities go in as if they were equalities, bounds first:
// while J is still a scaled permutation (diagonal H) each of them costs a single rotation. The
// equalities follow, and dual feasibility is then restored by dropping inequalities with
// negative multipliers, which gives a valid start for the dual method whatever the warm start.
// Without a warm start this is the classical start: the equality-constrained minimiser.
void GoldfarbIdnaniSolver::make_active_set(const std::vector<Index>& warm_start) {
  find_redundant_equalities();
  for (const bool sparse_pass : {true, false}) {
    for (const Index i : warm_start) {
      if (i < 0 || i >= num_in_ + 2 * n_) continue;
      const Index k = i < num_in_ ? num_eq_ + i : bound_constraint_[static_cast<std::size_t>(i - num_in_)];
      if (k < 0) continue;  // an infinite bound
      const auto slot = static_cast<std::size_t>(k);
      if (is_active_[slot] || (row_nonzeros_[slot] == 1) != sparse_pass) continue;
      project_normal(k);
      if (!normal_is_dependent()) add_constraint(k);
    }
  }
  // add_equality may append to redundant_eq_, hence indices rather than iterators.
  const std::size_t found_redundant = redundant_eq_.size();
  std::size_t next_redundant = 0;
  for (Index k = 0; k < num_eq_; ++k) {
    if (next_redundant < found_redundant && redundant_eq_[next_redundant] == k) {
      ++next_redundant;
    } else {
      add_equality(k);
    }
  }
  restore_dual_feasibility();
}

// Equality k is independent of the other equalities; if the warm-start rows already span it,
// the inequality contributing most to it is dropped until it fits.
void GoldfarbIdnaniSolver::add_equality(Index k) {
  for (;;) {
    project_normal(k);
    if (!normal_is_dependent()) {
      add_constraint(k);
      return;
    }
    const Index q = static_cast<Index>(active_.size());
    auto coefficients = r_step_.head(q);
    coefficients = d_.head(q);
    r_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(coefficients);
    Index largest = -1;
    double largest_weight = 0;
    for (Index pos = 0; pos < q; ++pos) {
      const double weight =
          std::abs(coefficients[pos]) * norm2_[active_[static_cast<std::size_t>(pos)]];
      if (is_inequality_at(pos) && weight > largest_weight) {
        largest_weight = weight;
        largest = pos;
      }
    }
    if (largest < 0) {  // dependent after all within rounding: the consistency check decides
      redundant_eq_.push_back(k);
      return;
    }
    drop_constraint(largest);
    ++iterations_;
  }
}

void GoldfarbIdnaniSolver::restore_dual_feasibility() {
  for (;;) {
    compute_primal_dual();
    Index worst = -1;
    double worst_force = 0;
    for (Index pos = 0; pos < static_cast<Index>(active_.size()); ++pos) {
      const double force = u_[pos] * norm2_[active_[static_cast<std::size_t>(pos)]];
      if (is_inequality_at(pos) && force < worst_force) {
        worst_force = force;
        worst = pos;
      }
    }
    if (worst < 0) return;
    drop_constraint(worst);
    ++iterations_;
  }
}

QpStatus GoldfarbIdnaniSolver::iterate(int max_iterations) {
  for (;;) {
    const Index p = most_violated_inequality();
    if (p < 0) return QpStatus::Optimal;
    double residual = residuals_[p];
    for (;;) {
      if (iterations_ >= max_iterations) return QpStatus::IterationLimit;
      project_normal(p);
      const Index q = static_cast<Index>(active_.size());
      const Index free = n_ - q;
      const bool dependent = normal_is_dependent();
      auto step = r_step_.head(q);
      step = d_.head(q);
      r_.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(step);

      // Largest dual step keeping the active inequality multipliers ≥ 0 (the first to reach 0
      // leaves the active set) and the step that makes row p active.
      double dual_step = kInfinity;
      Index blocking = -1;
      for (Index pos = 0; pos < q; ++pos) {
        if (is_inequality_at(pos) && step[pos] > 0 && u_[pos] / step[pos] < dual_step) {
          dual_step = u_[pos] / step[pos];
          blocking = pos;
        }
      }
      const double free_norm2 = d_.tail(free).squaredNorm();
      const double primal_step = dependent ? kInfinity : -residual / free_norm2;
      // a_p = Σ rⱼaⱼ over the active rows with no rⱼ > 0 on an inequality, so every feasible x has
      // a_pᵀx ≤ Σ rⱼbⱼ = a_pᵀx_current < b_p: a Farkas certificate of infeasibility.
      if (blocking < 0 && dependent) return QpStatus::Infeasible;

      ++iterations_;
      if (primal_step <= dual_step) {
        add_constraint(p);
        compute_primal_dual();
        break;
      }
      if (!dependent) {
        z_.noalias() = j_.rightCols(free) * d_.tail(free);
        x_ += dual_step * z_;
        residual += dual_step * free_norm2;
      }
      u_.head(q) -= dual_step * step;
      drop_constraint(blocking);
    }
  }
}

double GoldfarbIdnaniSolver::row_dot_x(Index k) const {
  const auto slot = static_cast<std::size_t>(k);
  if (dense_row_[slot]) return dense_rows_.row(k).dot(x_);
  double sum = 0;
  for (auto e = static_cast<std::size_t>(row_start_[slot]);
       e < static_cast<std::size_t>(row_start_[slot + 1]); ++e) {
    sum += entry_value_[e] * x_[entry_col_[e]];
  }
  return sum;
}

double GoldfarbIdnaniSolver::row_scale(Index k) const {
  return std::max(norm1_[k] * x_scale_, std::abs(rhs_[k]));
}

void GoldfarbIdnaniSolver::project_normal(Index k) {
  const auto slot = static_cast<std::size_t>(k);
  if (dense_row_[slot]) {
    d_.noalias() = j_.transpose() * dense_rows_.row(k).transpose();
    return;
  }
  d_.setZero();
  for (auto e = static_cast<std::size_t>(row_start_[slot]);
       e < static_cast<std::size_t>(row_start_[slot + 1]); ++e) {
    d_ += entry_value_[e] * j_.row(entry_col_[e]).transpose();
  }
}

bool GoldfarbIdnaniSolver::normal_is_dependent() const {
  const Index free = n_ - static_cast<Index>(active_.size());
  return d_.tail(free).norm() <= settings_.dependency_tolerance * d_.norm();
}

// Rotates the free columns of J so that d₂ = J₂ᵀa collapses onto its first entry; then
// JᵀN gains the column d(0..q). Entries of d already 0 need no rotation, which keeps additions
// cheap while J is still sparse (diagonal H, bound rows).
void GoldfarbIdnaniSolver::add_constraint(Index k) {
  const Index q = static_cast<Index>(active_.size());
  for (Index i = q + 1; i < n_; ++i) {
    if (d_[i] == 0.0) continue;
    const double h = std::hypot(d_[q], d_[i]);
    rotate_columns(q, i, d_[q] / h, d_[i] / h);
    d_[q] = h;
    d_[i] = 0.0;
  }
  r_.col(q).head(q + 1) = d_.head(q + 1);
  active_.push_back(k);
  is_active_[static_cast<std::size_t>(k)] = 1;
}

// Removing column `position` of R leaves it upper Hessenberg from there on; Givens rotations of
// rows (j, j+1), mirrored on the columns of J, make it triangular again.
void GoldfarbIdnaniSolver::drop_constraint(Index position) {
  const Index q = static_cast<Index>(active_.size());
  is_active_[static_cast<std::size_t>(active_[static_cast<std::size_t>(position)])] = 0;
  for (Index col = position; col + 1 < q; ++col) {
    r_.col(col).head(col + 2) = r_.col(col + 1).head(col + 2);
    u_[col] = u_[col + 1];
  }
  active_.erase(active_.begin() + position);
  for (Index j = position; j + 1 < q; ++j) {
    const double a = r_(j, j);
    const double b = r_(j + 1, j);
    if (b == 0.0) continue;
    const double h = std::hypot(a, b);
    const double c = a / h;
    const double s = b / h;
    r_(j, j) = h;
    r_(j + 1, j) = 0.0;
    for (Index col = j + 1; col + 1 < q; ++col) {
      const double upper = r_(j, col);
      const double lower = r_(j + 1, col);
      r_(j, col) = c * upper + s * lower;
      r_(j + 1, col) = c * lower - s * upper;
    }
    rotate_columns(j, j + 1, c, s);
  }
}

void GoldfarbIdnaniSolver::rotate_columns(Index i, Index j, double c, double s) {
  double* col_i = j_.col(i).data();
  double* col_j = j_.col(j).data();
  for (Index row = 0; row < n_; ++row) {
    const double a = col_i[row];
    const double b = col_j[row];
    col_i[row] = c * a + s * b;
    col_j[row] = c * b - s * a;
  }
  const double a = jt_g_[i];
  const double b = jt_g_[j];
  jt_g_[i] = c * a + s * b;
  jt_g_[j] = c * b - s * a;
}

// The minimiser with the active rows as equalities. In y = J⁻¹x the objective is
// ½‖y‖² + (Jᵀg)ᵀy and the active rows read Rᵀy₁ = b_A, so y₁ = R⁻ᵀb_A, y₂ = −(Jᵀg)₂ and the
// multipliers solve Ru = y₁ + (Jᵀg)₁.
void GoldfarbIdnaniSolver::compute_primal_dual() {
  const Index q = static_cast<Index>(active_.size());
  const auto triangle = r_.topLeftCorner(q, q).triangularView<Eigen::Upper>();
  auto y_active = y_.head(q);
  for (Index pos = 0; pos < q; ++pos) y_active[pos] = rhs_[active_[static_cast<std::size_t>(pos)]];
  triangle.transpose().solveInPlace(y_active);
  y_.tail(n_ - q) = -jt_g_.tail(n_ - q);
  x_.noalias() = j_ * y_;
  auto u_active = u_.head(q);
  u_active = y_active + jt_g_.head(q);
  triangle.solveInPlace(u_active);
}

void GoldfarbIdnaniSolver::compute_residuals() {
  for (Index k = 0; k < num_rows_; ++k) residuals_[k] = row_dot_x(k) - rhs_[k];
  x_scale_ = n_ > 0 ? x_.lpNorm<Eigen::Infinity>() : 0.0;
}

// The inactive inequality with the largest violation measured as a distance, −(a_kᵀx − b_k)/‖a_k‖;
// -1 when every one holds to the tolerance. Active rows hold to about 1e-14 relative, since x is
// recomputed from the factorisation after every full step, so a row duplicating an active one
// never counts as violated: that is what keeps degenerate vertices from cycling.
Index GoldfarbIdnaniSolver::most_violated_inequality() {
  compute_residuals();
  Index best = -1;
  double best_distance = 0;
  for (Index k = num_eq_; k < num_rows_; ++k) {
    if (is_active_[static_cast<std::size_t>(k)] ||
        residuals_[k] >= -settings_.tolerance * row_scale(k)) {
      continue;
    }
    const double distance = norm2_[k] > 0 ? residuals_[k] / norm2_[k] : -kInfinity;
    if (best < 0 || distance < best_distance) {
      best_distance = distance;
      best = k;
    }
  }
  return best;
}

void GoldfarbIdnaniSolver::write_solution(QpStatus status, const QpProblem& problem,
                                          QpSolution& solution) {
  solution.status = status;
  solution.x = x_;
  solution.eq_multipliers.setZero(num_eq_);
  solution.ineq_multipliers.setZero(num_in_);
  solution.lower_multipliers.setZero(n_);
  solution.upper_multipliers.setZero(n_);
  solution.active_inequalities.clear();
  solution.active_inequalities.reserve(static_cast<std::size_t>(n_));  // at most n are active
  for (std::size_t pos = 0; pos < active_.size(); ++pos) {
    const Index k = active_[pos];
    const double u = u_[static_cast<Index>(pos)];
    const double multiplier = std::max(u, 0.0);  // ≥ 0 up to rounding
    if (k < num_eq_) {
      solution.eq_multipliers[k] = u;
    } else if (k < num_eq_ + num_in_) {
      solution.ineq_multipliers[k - num_eq_] = multiplier;
      solution.active_inequalities.push_back(k - num_eq_);
    } else {
      const Index public_index = bound_public_[static_cast<std::size_t>(k - num_eq_ - num_in_)];
      const Index j = (public_index - num_in_) % n_;
      (public_index - num_in_ < n_ ? solution.lower_multipliers : solution.upper_multipliers)[j] = multiplier;
      solution.active_inequalities.push_back(public_index);
    }
  }
  std::sort(solution.active_inequalities.begin(), solution.active_inequalities.end());
  solution.iterations = iterations_;
  if (status == QpStatus::InvalidInput) {
    solution.objective = 0;
  } else if (diagonal_hessian_) {
    solution.objective =
        0.5 * x_.cwiseAbs2().dot(problem.hessian.diagonal()) + problem.gradient.dot(x_);
  } else {
    z_.noalias() = problem.hessian * x_;
    solution.objective = 0.5 * x_.dot(z_) + problem.gradient.dot(x_);
  }
}

}  // namespace stealthcov::qp
