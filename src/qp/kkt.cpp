#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "stealthcov/qp/qp_problem.hpp"

namespace stealthcov::qp {
namespace {

double ratio(double numerator, double denominator) {
  return numerator == 0.0 ? 0.0 : numerator / denominator;
}

double inf_norm(const Vector& v) { return v.size() == 0 ? 0.0 : v.lpNorm<Eigen::Infinity>(); }

struct RowResiduals {
  double primal = 0;  // max relative |a_iᵀx − b_i| (equalities) or violation (inequalities)
  double dual_feasibility = 0;
  double complementarity = 0;
};

RowResiduals row_residuals(const Matrix& a, const Vector& b, const Vector& x,
                           const Vector& multipliers, double gradient_scale, bool inequality) {
  RowResiduals out;
  const double x_norm = inf_norm(x);
  for (Index i = 0; i < b.size(); ++i) {
    const double residual = a.row(i).dot(x) - b[i];
    const double row_scale = std::max(a.row(i).lpNorm<1>() * x_norm, std::abs(b[i]));
    const double primal = inequality ? std::max(0.0, -residual) : std::abs(residual);
    out.primal = std::max(out.primal, ratio(primal, row_scale));
    if (!inequality) continue;
    const double force = ratio(std::abs(multipliers[i]) * a.row(i).lpNorm<Eigen::Infinity>(),
                               gradient_scale);
    if (multipliers[i] < 0) out.dual_feasibility = std::max(out.dual_feasibility, force);
    out.complementarity =
        std::max(out.complementarity, force * ratio(std::abs(residual), row_scale));
  }
  return out;
}

// The bounds of one side as rows sign·x_j ≥ sign·bound_j: primal, dual and complementarity.
RowResiduals bound_residuals(const Vector& bound, double sign, const Vector& x,
                             const Vector& multipliers, double gradient_scale) {
  RowResiduals out;
  const double x_norm = inf_norm(x);
  for (Index j = 0; j < bound.size(); ++j) {
    if (std::isinf(bound[j])) continue;  // no bound
    const double multiplier = multipliers.size() > 0 ? multipliers[j] : 0.0;
    const double residual = sign * (x[j] - bound[j]);
    const double row_scale = std::max(x_norm, std::abs(bound[j]));
    out.primal = std::max(out.primal, ratio(std::max(0.0, -residual), row_scale));
    const double force = ratio(std::abs(multiplier), gradient_scale);
    if (multiplier < 0) out.dual_feasibility = std::max(out.dual_feasibility, force);
    out.complementarity = std::max(out.complementarity, force * ratio(std::abs(residual), row_scale));
  }
  return out;
}

}  // namespace

double KktResiduals::max() const {
  return std::max({stationarity, equality, inequality, dual_feasibility, complementarity});
}

KktResiduals kkt_residuals(const QpProblem& problem, const QpSolution& solution) {
  check_dimensions(problem);
  const Index n = problem.num_variables();
  const Index p = problem.num_equalities();
  const Index q = problem.num_inequalities();
  if (solution.x.size() != n || solution.eq_multipliers.size() != p ||
      solution.ineq_multipliers.size() != q ||
      (solution.lower_multipliers.size() != n && solution.lower_multipliers.size() != 0) ||
      (solution.upper_multipliers.size() != n && solution.upper_multipliers.size() != 0)) {
    throw std::invalid_argument(
        "kkt_residuals: solution has x, eq_multipliers, ineq_multipliers, lower_multipliers, "
        "upper_multipliers of sizes " +
        std::to_string(solution.x.size()) + ", " + std::to_string(solution.eq_multipliers.size()) +
        ", " + std::to_string(solution.ineq_multipliers.size()) + ", " +
        std::to_string(solution.lower_multipliers.size()) + ", " +
        std::to_string(solution.upper_multipliers.size()) + "; expected " + std::to_string(n) +
        ", " + std::to_string(p) + ", " + std::to_string(q) + ", " + std::to_string(n) + ", " +
        std::to_string(n));
  }
  // One pass over the variables, column by column (contiguous, and no temporary vector): the
  // four forces of each variable, their ∞-norms and that of their sum.
  double hx_norm = 0, eq_norm = 0, ineq_norm = 0, imbalance = 0;
  for (Index j = 0; j < n; ++j) {
    const double hx = problem.hessian.col(j).dot(solution.x);  // H is symmetric
    const double eq = p > 0 ? problem.eq_matrix.col(j).dot(solution.eq_multipliers) : 0.0;
    double ineq = q > 0 ? problem.ineq_matrix.col(j).dot(solution.ineq_multipliers) : 0.0;
    if (solution.lower_multipliers.size() > 0) ineq += solution.lower_multipliers[j];
    if (solution.upper_multipliers.size() > 0) ineq -= solution.upper_multipliers[j];
    hx_norm = std::max(hx_norm, std::abs(hx));
    eq_norm = std::max(eq_norm, std::abs(eq));
    ineq_norm = std::max(ineq_norm, std::abs(ineq));
    imbalance = std::max(imbalance, std::abs(hx + problem.gradient[j] - eq - ineq));
  }
  const double gradient_scale = std::max({hx_norm, inf_norm(problem.gradient), eq_norm, ineq_norm});

  KktResiduals out;
  out.stationarity = ratio(imbalance, gradient_scale);
  if (p > 0) {
    out.equality = row_residuals(problem.eq_matrix, problem.eq_vector, solution.x,
                                 solution.eq_multipliers, gradient_scale, false)
                       .primal;
  }
  if (q > 0) {
    const RowResiduals rows = row_residuals(problem.ineq_matrix, problem.ineq_vector, solution.x,
                                            solution.ineq_multipliers, gradient_scale, true);
    out.inequality = rows.primal;
    out.dual_feasibility = rows.dual_feasibility;
    out.complementarity = rows.complementarity;
  }
  for (const RowResiduals& bounds :
       {bound_residuals(problem.lower, 1.0, solution.x, solution.lower_multipliers, gradient_scale),
        bound_residuals(problem.upper, -1.0, solution.x, solution.upper_multipliers, gradient_scale)}) {
    out.inequality = std::max(out.inequality, bounds.primal);
    out.dual_feasibility = std::max(out.dual_feasibility, bounds.dual_feasibility);
    out.complementarity = std::max(out.complementarity, bounds.complementarity);
  }
  return out;
}

}  // namespace stealthcov::qp
