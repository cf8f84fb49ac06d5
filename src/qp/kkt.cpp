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
      solution.ineq_multipliers.size() != q) {
    throw std::invalid_argument(
        "kkt_residuals: solution has x, eq_multipliers, ineq_multipliers of sizes " +
        std::to_string(solution.x.size()) + ", " + std::to_string(solution.eq_multipliers.size()) +
        ", " + std::to_string(solution.ineq_multipliers.size()) + "; expected " +
        std::to_string(n) + ", " + std::to_string(p) + ", " + std::to_string(q));
  }
  const Vector hx = problem.hessian * solution.x;
  const Vector eq_force =
      p > 0 ? Vector(problem.eq_matrix.transpose() * solution.eq_multipliers) : Vector::Zero(n);
  const Vector ineq_force =
      q > 0 ? Vector(problem.ineq_matrix.transpose() * solution.ineq_multipliers) : Vector::Zero(n);
  const double gradient_scale = std::max({inf_norm(hx), inf_norm(problem.gradient),
                                          inf_norm(eq_force), inf_norm(ineq_force)});

  KktResiduals out;
  out.stationarity =
      ratio(inf_norm(hx + problem.gradient - eq_force - ineq_force), gradient_scale);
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
  return out;
}

}  // namespace stealthcov::qp
