#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <iostream>
#include <limits>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "stealthcov/qp/goldfarb_idnani.hpp"
#include "stealthcov/qp/qp_problem.hpp"

namespace stealthcov::qp {
namespace {

constexpr double kKktTolerance = 1e-9;

class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}
  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(engine_);
  }
  double normal() { return std::normal_distribution<double>()(engine_); }
  Index integer(Index lo, Index hi) {  // inclusive
    return std::uniform_int_distribution<Index>(lo, hi)(engine_);
  }
  bool chance(double p) { return uniform(0.0, 1.0) < p; }
  Vector normal_vector(Index n) {
    Vector v(n);
    for (Index i = 0; i < n; ++i) v[i] = normal();
    return v;
  }
  Matrix normal_matrix(Index rows, Index cols) {
    Matrix m(rows, cols);
    for (Index j = 0; j < cols; ++j) {
      for (Index i = 0; i < rows; ++i) m(i, j) = normal();
    }
    return m;
  }
  std::vector<Index> permutation(Index n) {
    std::vector<Index> p(static_cast<std::size_t>(n));
    std::iota(p.begin(), p.end(), Index{0});
    std::shuffle(p.begin(), p.end(), engine_);
    return p;
  }

 private:
  std::mt19937_64 engine_;
};

// Diagonal: entries over two decades. Dense: random eigenvectors, eigenvalues over four decades.
Matrix random_hessian(Index n, bool diagonal, Random& rng) {
  const double decades = diagonal ? 1.0 : 2.0;
  Vector eigenvalues(n);
  for (Index i = 0; i < n; ++i) eigenvalues[i] = std::pow(10.0, rng.uniform(-decades, decades));
  if (diagonal) return eigenvalues.asDiagonal();
  const Matrix q = Eigen::HouseholderQR<Matrix>(rng.normal_matrix(n, n)).householderQ();
  const Matrix h = q * eigenvalues.asDiagonal() * q.transpose();
  return 0.5 * (h + h.transpose());
}

// Gaussian rows, a fraction of them replaced by bounds ±c·e_j.
Matrix random_rows(Index rows, Index n, double bound_fraction, Random& rng) {
  Matrix a = rng.normal_matrix(rows, n);
  for (Index i = 0; i < rows; ++i) {
    if (!rng.chance(bound_fraction)) continue;
    a.row(i).setZero();
    a(i, rng.integer(0, n - 1)) = (rng.chance(0.5) ? 1.0 : -1.0) * rng.uniform(0.5, 2.0);
  }
  return a;
}

struct Planted {
  QpProblem problem;
  Vector optimum;
};

// A problem whose optimum is x0 by construction: a random subset of the inequalities passes
// through x0 (some with zero multiplier, a degenerate touch), the others have slack, and g is
// chosen so that the KKT conditions hold at x0.
Planted planted_problem(Index n, Index p, Index q, bool diagonal, Random& rng) {
  Planted out;
  QpProblem& problem = out.problem;
  out.optimum = rng.normal_vector(n);
  const Vector& x0 = out.optimum;
  problem.hessian = random_hessian(n, diagonal, rng);
  problem.eq_matrix = rng.normal_matrix(p, n);
  problem.eq_vector = problem.eq_matrix * x0;
  problem.ineq_matrix = random_rows(q, n, 0.3, rng);
  problem.ineq_vector = problem.ineq_matrix * x0;
  const Index num_active = q == 0 ? 0 : rng.integer(0, std::min(q, n - p));
  const std::vector<Index> order = rng.permutation(q);
  Vector multipliers = Vector::Zero(q);
  for (Index r = 0; r < q; ++r) {
    const Index i = order[static_cast<std::size_t>(r)];
    if (r < num_active) {
      multipliers[i] = rng.chance(0.15) ? 0.0 : rng.uniform(0.1, 2.0);
    } else {
      problem.ineq_vector[i] -= rng.uniform(0.01, 1.0);
    }
  }
  problem.gradient = -problem.hessian * x0 + problem.eq_matrix.transpose() * rng.normal_vector(p) +
                     problem.ineq_matrix.transpose() * multipliers;
  return out;
}

// Feasible (x0 satisfies everything) but with a random gradient: the active set is whatever it is.
QpProblem random_gradient_problem(Index n, Index p, Index q, bool diagonal, Random& rng) {
  QpProblem problem = planted_problem(n, p, q, diagonal, rng).problem;
  problem.gradient = 5.0 * rng.normal_vector(n);
  return problem;
}

double relative_difference(const Vector& a, const Vector& b) {
  return (a - b).lpNorm<Eigen::Infinity>() / std::max(1.0, b.lpNorm<Eigen::Infinity>());
}

std::string describe(const QpSolution& solution, const QpProblem& problem) {
  std::ostringstream out;
  out << "status " << to_string(solution.status) << ", " << solution.iterations << " iterations";
  if (solution.x.size() == problem.num_variables()) {
    const KktResiduals r = kkt_residuals(problem, solution);
    out << std::scientific << std::setprecision(2) << ", kkt stationarity " << r.stationarity
        << " equality " << r.equality << " inequality " << r.inequality << " dual "
        << r.dual_feasibility << " complementarity " << r.complementarity;
  }
  return out.str();
}

void expect_optimal(const QpProblem& problem, const QpSolution& solution) {
  ASSERT_EQ(solution.status, QpStatus::Optimal) << describe(solution, problem);
  EXPECT_LT(kkt_residuals(problem, solution).max(), kKktTolerance) << describe(solution, problem);
  for (Index i = 0; i < solution.ineq_multipliers.size(); ++i) {
    EXPECT_GE(solution.ineq_multipliers[i], 0.0);
  }
}

QpProblem with_rows(QpProblem problem, const Matrix& eq_rows, const Vector& eq_rhs,
                    const Matrix& ineq_rows, const Vector& ineq_rhs) {
  const Index n = problem.num_variables();
  auto append = [n](Matrix& a, Vector& b, const Matrix& rows, const Vector& rhs) {
    Matrix a_new(a.rows() + rows.rows(), n);
    Vector b_new(b.size() + rhs.size());
    if (a.rows() > 0) a_new.topRows(a.rows()) = a;
    a_new.bottomRows(rows.rows()) = rows;
    b_new << b, rhs;
    a = a_new;
    b = b_new;
  };
  append(problem.eq_matrix, problem.eq_vector, eq_rows, eq_rhs);
  append(problem.ineq_matrix, problem.ineq_vector, ineq_rows, ineq_rhs);
  return problem;
}

QpProblem identity_problem(Index n, const Vector& gradient) {
  QpProblem problem;
  problem.hessian = Matrix::Identity(n, n);
  problem.gradient = gradient;
  return problem;
}

// ---------------------------------------------------------------------------------------------
// Independent reference for tiny problems: every subset of inequalities taken as equalities
// (linearly independent with the equalities), the KKT system solved directly, the feasible
// candidate with nonnegative multipliers and lowest objective kept. nullopt: infeasible.
std::optional<Vector> brute_force(const QpProblem& problem) {
  const Index n = problem.num_variables();
  const Index p = problem.num_equalities();
  const Index q = problem.num_inequalities();
  std::optional<Vector> best;
  double best_objective = std::numeric_limits<double>::infinity();
  for (std::uint32_t mask = 0; mask < (1u << q); ++mask) {
    std::vector<Index> subset;
    for (Index i = 0; i < q; ++i) {
      if (mask & (1u << i)) subset.push_back(i);
    }
    const Index m = p + static_cast<Index>(subset.size());
    if (m > n) continue;
    Matrix a(m, n);
    Vector b(m);
    if (p > 0) {
      a.topRows(p) = problem.eq_matrix;
      b.head(p) = problem.eq_vector;
    }
    for (std::size_t s = 0; s < subset.size(); ++s) {
      a.row(p + static_cast<Index>(s)) = problem.ineq_matrix.row(subset[s]);
      b[p + static_cast<Index>(s)] = problem.ineq_vector[subset[s]];
    }
    if (m > 0 && Eigen::FullPivLU<Matrix>(a).rank() < m) continue;
    Matrix kkt = Matrix::Zero(n + m, n + m);
    kkt.topLeftCorner(n, n) = problem.hessian;
    kkt.topRightCorner(n, m) = -a.transpose();
    kkt.bottomLeftCorner(m, n) = a;
    Vector rhs(n + m);
    rhs << -problem.gradient, b;
    const Vector solution = kkt.fullPivLu().solve(rhs);
    const Vector x = solution.head(n);
    bool valid = true;
    for (Index s = p; s < m; ++s) valid = valid && solution[n + s] >= -1e-9;
    for (Index i = 0; i < q; ++i) {
      const double slack = problem.ineq_matrix.row(i).dot(x) - problem.ineq_vector[i];
      valid = valid && slack >= -1e-9 * (1.0 + std::abs(problem.ineq_vector[i]));
    }
    if (!valid) continue;
    const double objective = 0.5 * x.dot(problem.hessian * x) + problem.gradient.dot(x);
    if (objective < best_objective) {
      best_objective = objective;
      best = x;
    }
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Infeasible by a Farkas certificate: y ≥ 0 on some inequality rows (one of them built from the
// others) and λ on the equalities with Σyᵢaᵢ + A_eqᵀλ = 0 but Σyᵢbᵢ + λᵀb_eq > 0.
QpProblem certified_infeasible(Index n, Index p, Index q, Random& rng) {
  QpProblem problem = random_gradient_problem(n, p, q, rng.chance(0.5), rng);
  const std::vector<Index> order = rng.permutation(q);
  const Index target = order[0];
  const Index support = rng.integer(p > 0 ? 0 : 1, std::min<Index>(n, q - 1));
  Vector combination = Vector::Zero(n);
  double combined_rhs = 0;
  for (Index s = 1; s <= support; ++s) {
    const Index i = order[static_cast<std::size_t>(s)];
    const double y = rng.uniform(0.1, 1.0);
    combination += y * problem.ineq_matrix.row(i).transpose();
    combined_rhs += y * problem.ineq_vector[i];
  }
  if (p > 0 && (support == 0 || rng.chance(0.5))) {
    const Vector lambda = rng.normal_vector(p);
    combination += problem.eq_matrix.transpose() * lambda;
    combined_rhs += lambda.dot(problem.eq_vector);
  }
  const double y_target = rng.uniform(0.1, 1.0);
  const double margin = rng.uniform(0.1, 1.0) * std::sqrt(static_cast<double>(n));
  problem.ineq_matrix.row(target) = -combination.transpose() / y_target;
  problem.ineq_vector[target] = (margin - combined_rhs) / y_target;
  return problem;
}

// ---------------------------------------------------------------------------------------------
// The controller's shape: 32 drones × 5 inputs plus one slack each, H = 2·diag(1, …, 1e4, …),
// 3 + 2 equality rows on the inputs, a ±0.05 box on every input (some tightened), one
// performance row per drone (normalised β on its inputs plus its slack) and slack ≥ 0.
struct ControllerShape {
  QpProblem problem;
  Vector lower;
  Vector upper;
};

ControllerShape controller_problem(Random& rng) {
  constexpr Index kDrones = 32;
  constexpr Index kInputs = 5 * kDrones;
  constexpr Index kVars = kInputs + kDrones;
  ControllerShape out;
  QpProblem& problem = out.problem;
  problem.hessian = Matrix::Zero(kVars, kVars);
  problem.hessian.diagonal().head(kInputs).setConstant(2.0);
  problem.hessian.diagonal().tail(kDrones).setConstant(2.0e4);
  problem.gradient = Vector::Zero(kVars);
  problem.gradient.head(kInputs) = -0.2 * rng.normal_vector(kInputs);

  out.lower = Vector::Constant(kInputs, -0.05);
  out.upper = Vector::Constant(kInputs, 0.05);
  Vector inside(kInputs);
  for (Index v = 0; v < kInputs; ++v) {
    if (rng.chance(0.2)) out.lower[v] = rng.uniform(-0.05, 0.0);
    if (rng.chance(0.2)) out.upper[v] = rng.uniform(0.0, 0.05);
    if (rng.chance(0.05)) out.upper[v] = out.lower[v];  // a pinned input
    inside[v] = rng.uniform(out.lower[v], out.upper[v]);
  }
  problem.eq_matrix = Matrix::Zero(5, kVars);
  problem.eq_matrix.leftCols(kInputs) = rng.normal_matrix(5, kInputs);
  problem.eq_vector = problem.eq_matrix.leftCols(kInputs) * inside;

  const Index box_rows = 2 * kInputs;
  problem.ineq_matrix = Matrix::Zero(box_rows + 2 * kDrones, kVars);
  problem.ineq_vector = Vector::Zero(box_rows + 2 * kDrones);
  for (Index v = 0; v < kInputs; ++v) {
    problem.ineq_matrix(2 * v, v) = 1.0;
    problem.ineq_vector[2 * v] = out.lower[v];
    problem.ineq_matrix(2 * v + 1, v) = -1.0;
    problem.ineq_vector[2 * v + 1] = -out.upper[v];
  }
  for (Index i = 0; i < kDrones; ++i) {
    problem.ineq_matrix(box_rows + i, kInputs + i) = 1.0;
    const Index row = box_rows + kDrones + i;
    const Vector beta = rng.normal_vector(5);
    problem.ineq_matrix.block(row, 5 * i, 1, 5) = beta.transpose() / beta.norm();
    problem.ineq_matrix(row, kInputs + i) = 1.0;
    problem.ineq_vector[row] = rng.uniform(-0.05, 0.2);
  }
  return out;
}


// ---------------------------------------------------------------------------------------------
// Bounds l ≤ x ≤ u against the same bounds written as rows e_jᵀx ≥ l_j, −e_jᵀx ≥ −u_j (the old
// dense formulation). Random bounds around a feasible point x0 (so the problem stays feasible):
// some infinite, some pinned (l = u), many of them cutting the unconstrained optimum.
struct Bounded {
  QpProblem problem;  // with lower/upper
  QpProblem rows;     // the same with the bounds appended to A_in
};

Bounded with_random_bounds(QpProblem problem, const Vector& x0, Random& rng) {
  const Index n = problem.num_variables();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  problem.lower = Vector::Constant(n, -kInf);
  problem.upper = Vector::Constant(n, kInf);
  for (Index j = 0; j < n; ++j) {
    if (rng.chance(0.7)) problem.lower[j] = x0[j] - rng.uniform(0.0, 0.5);
    if (rng.chance(0.7)) problem.upper[j] = x0[j] + rng.uniform(0.0, 0.5);
    if (rng.chance(0.05)) problem.lower[j] = problem.upper[j] = x0[j];
  }
  if (rng.chance(0.2)) problem.lower.resize(0);  // no lower bounds at all
  Bounded out{problem, problem};
  std::vector<Vector> rows;
  std::vector<double> rhs;
  for (const bool upper : {false, true}) {
    const Vector& bound = upper ? problem.upper : problem.lower;
    for (Index j = 0; j < bound.size(); ++j) {
      if (std::isinf(bound[j])) continue;
      rows.push_back((upper ? -1.0 : 1.0) * Vector::Unit(n, j));
      rhs.push_back(upper ? -bound[j] : bound[j]);
    }
  }
  Matrix bound_rows(static_cast<Index>(rows.size()), n);
  Vector bound_rhs(static_cast<Index>(rows.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    bound_rows.row(static_cast<Index>(r)) = rows[r].transpose();
    bound_rhs[static_cast<Index>(r)] = rhs[r];
  }
  out.rows = with_rows(problem, Matrix(0, n), Vector(0), bound_rows, bound_rhs);
  out.rows.lower.resize(0);
  out.rows.upper.resize(0);
  return out;
}

void expect_bounds_hold(const QpProblem& problem, const QpSolution& solution) {
  for (Index j = 0; j < problem.lower.size(); ++j) {
    EXPECT_GE(solution.x[j], problem.lower[j] - 1e-12 * std::max(1.0, std::abs(problem.lower[j])));
    EXPECT_GE(solution.lower_multipliers[j], 0.0);
  }
  for (Index j = 0; j < problem.upper.size(); ++j) {
    EXPECT_LE(solution.x[j], problem.upper[j] + 1e-12 * std::max(1.0, std::abs(problem.upper[j])));
    EXPECT_GE(solution.upper_multipliers[j], 0.0);
  }
}

// =============================================================================================

TEST(QpStatusTest, Names) {
  EXPECT_STREQ(to_string(QpStatus::Optimal), "Optimal");
  EXPECT_STREQ(to_string(QpStatus::Infeasible), "Infeasible");
  EXPECT_STREQ(to_string(QpStatus::IterationLimit), "IterationLimit");
  EXPECT_STREQ(to_string(QpStatus::InvalidInput), "InvalidInput");
}

TEST(GoldfarbIdnaniTest, UnconstrainedAndSimpleBound) {
  GoldfarbIdnaniSolver solver;
  QpProblem problem = identity_problem(2, Vector2(-1.0, 2.0));
  QpSolution solution = solver.solve(problem);
  expect_optimal(problem, solution);
  EXPECT_LT(relative_difference(solution.x, Vector2(1.0, -2.0)), 1e-15);
  EXPECT_NEAR(solution.objective, -2.5, 1e-15);
  EXPECT_TRUE(solution.active_inequalities.empty());

  // x₀ ≤ 0.5 and x₁ ≥ 0: both bind.
  problem.ineq_matrix = (Matrix(2, 2) << -1, 0, 0, 1).finished();
  problem.ineq_vector = Vector2(-0.5, 0.0);
  solution = solver.solve(problem);
  expect_optimal(problem, solution);
  EXPECT_LT(relative_difference(solution.x, Vector2(0.5, 0.0)), 1e-15);
  EXPECT_NEAR(solution.ineq_multipliers[0], 0.5, 1e-15);
  EXPECT_NEAR(solution.ineq_multipliers[1], 2.0, 1e-15);
  EXPECT_EQ(solution.active_inequalities, (std::vector<Index>{0, 1}));
}

TEST(GoldfarbIdnaniTest, EqualityOnlyAndNoVariables) {
  GoldfarbIdnaniSolver solver;
  // min ½‖x‖² s.t. x₀ + x₁ + x₂ = 3 → x = (1, 1, 1), λ = 1.
  QpProblem problem = identity_problem(3, Vector::Zero(3));
  problem.eq_matrix = Matrix::Ones(1, 3);
  problem.eq_vector = Vector::Constant(1, 3.0);
  const QpSolution solution = solver.solve(problem);
  expect_optimal(problem, solution);
  EXPECT_LT(relative_difference(solution.x, Vector::Ones(3)), 1e-15);
  EXPECT_NEAR(solution.eq_multipliers[0], 1.0, 1e-15);

  QpProblem empty;
  empty.ineq_matrix = Matrix::Zero(1, 0);
  empty.ineq_vector = Vector::Constant(1, -1.0);
  EXPECT_EQ(solver.solve(empty).status, QpStatus::Optimal);
  empty.ineq_vector[0] = 1.0;
  EXPECT_EQ(solver.solve(empty).status, QpStatus::Infeasible);
}

TEST(GoldfarbIdnaniTest, RandomPlantedOptimum) {
  Random rng(20240601);
  GoldfarbIdnaniSolver solver;
  for (int trial = 0; trial < 300; ++trial) {
    const Index n = trial % 6 == 5 ? rng.integer(60, 200) : rng.integer(2, 40);
    const Index p = rng.integer(0, std::min<Index>(5, n - 1));
    const Index q = rng.integer(0, std::min<Index>(3 * n, 400));
    const bool diagonal = trial % 2 == 0;
    SCOPED_TRACE("trial " + std::to_string(trial) + ": n=" + std::to_string(n) + " p=" +
                 std::to_string(p) + " q=" + std::to_string(q) +
                 (diagonal ? " diagonal" : " dense"));
    const Planted planted = planted_problem(n, p, q, diagonal, rng);
    const QpSolution solution = solver.solve(planted.problem);
    expect_optimal(planted.problem, solution);
    EXPECT_LT(relative_difference(solution.x, planted.optimum), 1e-8);
  }
}

TEST(GoldfarbIdnaniTest, RandomGradient) {
  Random rng(7);
  GoldfarbIdnaniSolver solver;
  for (int trial = 0; trial < 300; ++trial) {
    const Index n = trial % 6 == 5 ? rng.integer(60, 200) : rng.integer(2, 40);
    const Index p = rng.integer(0, std::min<Index>(5, n - 1));
    const Index q = rng.integer(0, std::min<Index>(3 * n, 400));
    const bool diagonal = trial % 2 == 1;
    SCOPED_TRACE("trial " + std::to_string(trial) + ": n=" + std::to_string(n) + " p=" +
                 std::to_string(p) + " q=" + std::to_string(q) +
                 (diagonal ? " diagonal" : " dense"));
    const QpProblem problem = random_gradient_problem(n, p, q, diagonal, rng);
    expect_optimal(problem, solver.solve(problem));
  }
}

TEST(GoldfarbIdnaniTest, MatchesBruteForceOnSmallProblems) {
  Random rng(99);
  GoldfarbIdnaniSolver solver;
  int feasible = 0;
  int infeasible = 0;
  for (int trial = 0; trial < 600; ++trial) {
    const Index n = rng.integer(1, 4);
    QpProblem problem;
    problem.hessian = random_hessian(n, trial % 3 == 0, rng);
    problem.gradient = 2.0 * rng.normal_vector(n);
    const Index p = rng.integer(0, std::min<Index>(2, n - 1));
    problem.eq_matrix = rng.normal_matrix(p, n);
    problem.eq_vector = rng.normal_vector(p);
    const Index q = rng.integer(0, 6);
    problem.ineq_matrix = random_rows(q, n, 0.3, rng);
    problem.ineq_vector = rng.normal_vector(q) - Vector::Constant(q, 0.5);
    SCOPED_TRACE("trial " + std::to_string(trial));

    const std::optional<Vector> reference = brute_force(problem);
    const QpSolution solution = solver.solve(problem);
    if (reference) {
      ++feasible;
      expect_optimal(problem, solution);
      EXPECT_LT(relative_difference(solution.x, *reference), 1e-9);
    } else {
      ++infeasible;
      EXPECT_EQ(solution.status, QpStatus::Infeasible) << describe(solution, problem);
    }
  }
  // Both outcomes must actually be exercised.
  EXPECT_GT(feasible, 200);
  EXPECT_GT(infeasible, 50);
}

TEST(GoldfarbIdnaniDegenerateTest, RedundantEqualities) {
  Random rng(3);
  GoldfarbIdnaniSolver solver;
  for (int trial = 0; trial < 40; ++trial) {
    const Index n = rng.integer(4, 50);
    const Planted planted = planted_problem(n, 3, rng.integer(0, 2 * n), trial % 2 == 0, rng);
    const QpProblem& base = planted.problem;
    // Row 0 repeated, row 0 scaled, a combination of rows 1 and 2, and a zero row with b = 0.
    Matrix rows(4, n);
    Vector rhs(4);
    rows.row(0) = base.eq_matrix.row(0);
    rhs[0] = base.eq_vector[0];
    rows.row(1) = -3.0 * base.eq_matrix.row(0);
    rhs[1] = -3.0 * base.eq_vector[0];
    rows.row(2) = 0.7 * base.eq_matrix.row(1) - 1.3 * base.eq_matrix.row(2);
    rhs[2] = 0.7 * base.eq_vector[1] - 1.3 * base.eq_vector[2];
    rows.row(3).setZero();
    rhs[3] = 0.0;
    const QpProblem problem = with_rows(base, rows, rhs, Matrix(0, n), Vector(0));
    SCOPED_TRACE("trial " + std::to_string(trial));
    const QpSolution solution = solver.solve(problem);
    expect_optimal(problem, solution);
    EXPECT_LT(relative_difference(solution.x, planted.optimum), 1e-8);
    EXPECT_LT(relative_difference(solution.x, solver.solve(base).x), 1e-9);
    // Redundant equalities must not cost the warm start its rows.
    const QpSolution warm = solver.solve(problem, solution.active_inequalities);
    expect_optimal(problem, warm);
    EXPECT_LE(warm.iterations, solution.iterations);
  }
}

TEST(GoldfarbIdnaniDegenerateTest, DuplicatedParallelAndZeroInequalities) {
  Random rng(4);
  GoldfarbIdnaniSolver solver;
  for (int trial = 0; trial < 40; ++trial) {
    const Index n = rng.integer(3, 80);
    const Index q = rng.integer(1, 2 * n);
    const Planted planted = planted_problem(n, rng.integer(0, 2), q, trial % 2 == 1, rng);
    const QpProblem& base = planted.problem;
    const QpSolution base_solution = solver.solve(base);
    ASSERT_EQ(base_solution.status, QpStatus::Optimal);
    // Every active row three more times (exact, scaled by 2, scaled by 0.5), a weaker parallel
    // copy of every row, and zero rows with b = 0 and b < 0.
    std::vector<Index> active = base_solution.active_inequalities;
    const Index extra = 3 * static_cast<Index>(active.size()) + q + 2;
    Matrix rows = Matrix::Zero(extra, n);
    Vector rhs = Vector::Zero(extra);
    Index row = 0;
    for (const Index i : active) {
      for (const double scale : {1.0, 2.0, 0.5}) {
        rows.row(row) = scale * base.ineq_matrix.row(i);
        rhs[row++] = scale * base.ineq_vector[i];
      }
    }
    for (Index i = 0; i < q; ++i) {
      rows.row(row) = 4.0 * base.ineq_matrix.row(i);
      rhs[row++] = 4.0 * base.ineq_vector[i] - rng.uniform(0.0, 1.0);
    }
    rhs[row++] = 0.0;
    rhs[row++] = -1.0;
    const QpProblem problem = with_rows(base, Matrix(0, n), Vector(0), rows, rhs);
    SCOPED_TRACE("trial " + std::to_string(trial));
    const QpSolution solution = solver.solve(problem);
    expect_optimal(problem, solution);
    EXPECT_LT(relative_difference(solution.x, base_solution.x), 1e-9);
    EXPECT_LT(solution.iterations, 4 * (problem.num_inequalities() + n));
  }
}

TEST(GoldfarbIdnaniDegenerateTest, ManyConstraintsActiveAtOneVertex) {
  // x ≥ 0 written three times plus sums, all tight at the optimum x = 0.
  GoldfarbIdnaniSolver solver;
  QpProblem problem = identity_problem(3, Vector(Eigen::Vector3d(1.0, 2.0, 3.0)));
  Matrix rows(14, 3);
  rows.topRows(3).setIdentity();
  rows.middleRows(3, 3).setIdentity();
  rows.middleRows(6, 3) = 2.0 * Matrix::Identity(3, 3);
  rows.row(9) << 1, 1, 1;
  rows.row(10) << 1, 1, 0;
  rows.row(11) << 0, 1, 1;
  rows.row(12) << 1, 0, 1;
  rows.row(13) << 2, 1, 1;
  problem.ineq_matrix = rows;
  problem.ineq_vector = Vector::Zero(14);
  QpSolution solution = solver.solve(problem);
  expect_optimal(problem, solution);
  EXPECT_LT(solution.x.lpNorm<Eigen::Infinity>(), 1e-15);

  // Random cones: 2n..3n rows through x0, g a nonnegative combination of them → x0 optimal.
  Random rng(5);
  for (int trial = 0; trial < 60; ++trial) {
    const Index n = rng.integer(2, 40);
    const Index m = rng.integer(2 * n, 3 * n);
    const Vector x0 = rng.normal_vector(n);
    QpProblem cone;
    cone.hessian = random_hessian(n, trial % 2 == 0, rng);
    cone.ineq_matrix = random_rows(m + n, n, 0.3, rng);
    cone.ineq_vector = cone.ineq_matrix * x0;
    cone.ineq_vector.tail(n).array() -= 1.0;
    Vector multipliers = Vector::Zero(m + n);
    for (Index i = 0; i < m; ++i) multipliers[i] = rng.chance(0.3) ? 0.0 : rng.uniform(0.0, 1.0);
    cone.gradient = -cone.hessian * x0 + cone.ineq_matrix.transpose() * multipliers;
    SCOPED_TRACE("cone trial " + std::to_string(trial));
    solution = solver.solve(cone);
    expect_optimal(cone, solution);
    EXPECT_LT(relative_difference(solution.x, x0), 1e-9);
  }
}

TEST(GoldfarbIdnaniInfeasibleTest, SimpleCases) {
  GoldfarbIdnaniSolver solver;
  const Index n = 3;
  const QpProblem base = identity_problem(n, Vector::Ones(n));

  QpProblem opposite = base;  // x₁ ≥ 1 and x₁ ≤ 0
  opposite.ineq_matrix = (Matrix(2, n) << 0, 1, 0, 0, -1, 0).finished();
  opposite.ineq_vector = Vector2(1.0, 0.0);
  EXPECT_EQ(solver.solve(opposite).status, QpStatus::Infeasible);

  QpProblem inconsistent = base;  // x₀ + x₁ = 1 and x₀ + x₁ = 2
  inconsistent.eq_matrix = (Matrix(2, n) << 1, 1, 0, 1, 1, 0).finished();
  inconsistent.eq_vector = Vector2(1.0, 2.0);
  EXPECT_EQ(solver.solve(inconsistent).status, QpStatus::Infeasible);

  QpProblem combination = base;  // third row = first + second, right-hand side off by 0.5
  combination.eq_matrix = (Matrix(3, n) << 1, 2, 0, 0, 1, -1, 1, 3, -1).finished();
  combination.eq_vector = Eigen::Vector3d(1.0, 2.0, 3.5);
  EXPECT_EQ(solver.solve(combination).status, QpStatus::Infeasible);
  combination.eq_vector[2] = 3.0;
  expect_optimal(combination, solver.solve(combination));

  QpProblem zero_row = base;  // 0·x ≥ 1
  zero_row.ineq_matrix = Matrix::Zero(2, n);
  zero_row.ineq_matrix(0, 0) = 1.0;
  zero_row.ineq_vector = Vector2(-1.0, 1.0);
  EXPECT_EQ(solver.solve(zero_row).status, QpStatus::Infeasible);

  QpProblem zero_eq = base;  // 0·x = 1
  zero_eq.eq_matrix = Matrix::Zero(1, n);
  zero_eq.eq_vector = Vector::Constant(1, 1.0);
  EXPECT_EQ(solver.solve(zero_eq).status, QpStatus::Infeasible);

  QpProblem versus_bounds = base;  // Σx = 4 with x ≤ 1
  versus_bounds.eq_matrix = Matrix::Ones(1, n);
  versus_bounds.eq_vector = Vector::Constant(1, 4.0);
  versus_bounds.ineq_matrix = -Matrix::Identity(n, n);
  versus_bounds.ineq_vector = -Vector::Ones(n);
  EXPECT_EQ(solver.solve(versus_bounds).status, QpStatus::Infeasible);
  versus_bounds.eq_vector[0] = 3.0;  // exactly the corner: feasible, degenerate
  const QpSolution corner = solver.solve(versus_bounds);
  expect_optimal(versus_bounds, corner);
  EXPECT_LT(relative_difference(corner.x, Vector::Ones(n)), 1e-15);
}

TEST(GoldfarbIdnaniInfeasibleTest, RandomCertifiedInfeasible) {
  Random rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const Index n = trial % 5 == 4 ? rng.integer(40, 120) : rng.integer(2, 30);
    const Index p = rng.integer(0, std::min<Index>(4, n - 1));
    const Index q = rng.integer(2, 3 * n);
    SCOPED_TRACE("trial " + std::to_string(trial) + ": n=" + std::to_string(n) + " p=" +
                 std::to_string(p) + " q=" + std::to_string(q));
    const QpProblem problem = certified_infeasible(n, p, q, rng);
    GoldfarbIdnaniSolver solver;
    const QpSolution solution = solver.solve(problem);
    EXPECT_EQ(solution.status, QpStatus::Infeasible) << describe(solution, problem);
    // A stale warm start must not rescue it either.
    std::vector<Index> warm(static_cast<std::size_t>(std::min(q, n)));
    std::iota(warm.begin(), warm.end(), Index{0});
    EXPECT_EQ(solver.solve(problem, warm).status, QpStatus::Infeasible);
  }
}

TEST(GoldfarbIdnaniTest, IterationLimit) {
  Random rng(12);
  Planted planted = planted_problem(40, 2, 80, false, rng);
  const QpSolution cold = GoldfarbIdnaniSolver().solve(planted.problem);
  ASSERT_EQ(cold.status, QpStatus::Optimal);
  ASSERT_GT(cold.iterations, 1);

  const QpSolution limited =
      GoldfarbIdnaniSolver(QpSettings{.max_iterations = 1}).solve(planted.problem);
  EXPECT_EQ(limited.status, QpStatus::IterationLimit);
  EXPECT_EQ(limited.iterations, 1);

  // Exactly enough iterations is not a limit.
  const QpSolution exact =
      GoldfarbIdnaniSolver(QpSettings{.max_iterations = cold.iterations}).solve(planted.problem);
  EXPECT_EQ(exact.status, QpStatus::Optimal);
  EXPECT_EQ(exact.x, cold.x);
}

TEST(GoldfarbIdnaniTest, WarmStart) {
  Random rng(13);
  GoldfarbIdnaniSolver solver;
  for (int trial = 0; trial < 40; ++trial) {
    const Index n = trial % 4 == 3 ? rng.integer(80, 150) : rng.integer(5, 40);
    const Index q = rng.integer(n, 3 * n);
    QpProblem problem = random_gradient_problem(n, rng.integer(0, 3), q, trial % 2 == 0, rng);
    SCOPED_TRACE("trial " + std::to_string(trial));
    const QpSolution previous = solver.solve(problem);
    ASSERT_EQ(previous.status, QpStatus::Optimal);

    // Same problem, exact active set.
    const QpSolution again = solver.solve(problem, previous.active_inequalities);
    expect_optimal(problem, again);
    EXPECT_LT(relative_difference(again.x, previous.x), 1e-12);
    EXPECT_LE(again.iterations, previous.iterations);

    // Next "control step": the data moved a little; the old active set is now stale.
    problem.gradient += 0.05 * rng.normal_vector(n);
    problem.ineq_vector -= 0.01 * rng.normal_vector(q).cwiseAbs();
    const QpSolution cold = solver.solve(problem);
    ASSERT_EQ(cold.status, QpStatus::Optimal);
    const QpSolution warm = solver.solve(problem, previous.active_inequalities);
    expect_optimal(problem, warm);
    EXPECT_LT(relative_difference(warm.x, cold.x), 1e-12);

    // Garbage: out of range, negative, repeated, and every row at once.
    std::vector<Index> garbage = {-3, q, q + 7, 0, 0, 1, 1};
    for (int k = 0; k < 20; ++k) garbage.push_back(rng.integer(0, q - 1));
    std::vector<Index> everything(static_cast<std::size_t>(q));
    std::iota(everything.begin(), everything.end(), Index{0});
    for (const std::vector<Index>& start : {garbage, everything}) {
      const QpSolution stale = solver.solve(problem, start);
      expect_optimal(problem, stale);
      EXPECT_LT(relative_difference(stale.x, cold.x), 1e-12);
    }
  }
}

TEST(GoldfarbIdnaniTest, ControllerShapedBoundsAsRows) {
  Random rng(14);
  GoldfarbIdnaniSolver solver;
  ControllerShape shape = controller_problem(rng);
  QpProblem& problem = shape.problem;
  ASSERT_EQ(problem.num_variables(), 192);
  ASSERT_EQ(problem.num_inequalities(), 384);

  QpSolution cold;
  QpSolution warm;
  solver.solve(problem, {}, warm);
  expect_optimal(problem, warm);
  for (Index v = 0; v < 160; ++v) {
    EXPECT_GE(warm.x[v], shape.lower[v] - 1e-15);
    EXPECT_LE(warm.x[v], shape.upper[v] + 1e-15);
  }

  using Clock = std::chrono::steady_clock;
  Clock::duration cold_time{};
  Clock::duration warm_time{};
  int cold_iterations = 0;
  int warm_iterations = 0;
  constexpr int kSteps = 20;
  for (int step = 0; step < kSteps; ++step) {
    const std::vector<Index> previous = warm.active_inequalities;
    problem.gradient.head(160) += 0.02 * rng.normal_vector(160);
    problem.ineq_vector.tail(32) += 0.01 * rng.normal_vector(32);
    const auto t0 = Clock::now();
    solver.solve(problem, {}, cold);
    const auto t1 = Clock::now();
    solver.solve(problem, previous, warm);
    const auto t2 = Clock::now();
    cold_time += t1 - t0;
    warm_time += t2 - t1;
    cold_iterations += cold.iterations;
    warm_iterations += warm.iterations;
    SCOPED_TRACE("step " + std::to_string(step));
    expect_optimal(problem, cold);
    expect_optimal(problem, warm);
    EXPECT_LT(relative_difference(warm.x, cold.x), 1e-12);
  }
  EXPECT_LT(warm_iterations, cold_iterations);
  const auto micros = [](Clock::duration d) {
    return std::chrono::duration_cast<std::chrono::microseconds>(d).count() / kSteps;
  };
  std::cout << "[ controller shape ] cold " << cold_iterations / kSteps << " iterations, "
            << micros(cold_time) << " us; warm " << warm_iterations / kSteps << " iterations, "
            << micros(warm_time) << " us (per solve)\n";
}

TEST(GoldfarbIdnaniTest, DenseHessianMatchesDiagonalPath) {
  // A 1e-300 coupling makes H formally dense: the Cholesky path must agree with the diagonal one.
  Random rng(15);
  Planted planted = planted_problem(30, 2, 60, true, rng);
  const QpSolution diagonal = GoldfarbIdnaniSolver().solve(planted.problem);
  QpProblem dense = planted.problem;
  dense.hessian(0, 1) = dense.hessian(1, 0) = 1e-300;
  const QpSolution general = GoldfarbIdnaniSolver().solve(dense);
  expect_optimal(planted.problem, diagonal);
  expect_optimal(dense, general);
  EXPECT_LT(relative_difference(general.x, diagonal.x), 1e-12);
}

TEST(GoldfarbIdnaniInputTest, InvalidData) {
  GoldfarbIdnaniSolver solver;
  const QpProblem base = identity_problem(2, Vector2(1.0, -1.0));

  QpProblem nan_gradient = base;
  nan_gradient.gradient[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solver.solve(nan_gradient).status, QpStatus::InvalidInput);

  QpProblem inf_row = base;
  inf_row.ineq_matrix = (Matrix(1, 2) << 1.0, std::numeric_limits<double>::infinity()).finished();
  inf_row.ineq_vector = Vector::Zero(1);
  EXPECT_EQ(solver.solve(inf_row).status, QpStatus::InvalidInput);

  QpProblem singular = base;
  singular.hessian(1, 1) = 0.0;
  EXPECT_EQ(solver.solve(singular).status, QpStatus::InvalidInput);

  QpProblem negative = base;
  negative.hessian(0, 0) = -1.0;
  EXPECT_EQ(solver.solve(negative).status, QpStatus::InvalidInput);

  QpProblem indefinite = base;
  indefinite.hessian << 1.0, 2.0, 2.0, 1.0;
  EXPECT_EQ(solver.solve(indefinite).status, QpStatus::InvalidInput);

  QpProblem asymmetric = base;
  asymmetric.hessian(0, 1) = 0.5;
  EXPECT_EQ(solver.solve(asymmetric).status, QpStatus::InvalidInput);

  const QpSolution invalid = solver.solve(indefinite);
  EXPECT_EQ(invalid.x.size(), 2);
  EXPECT_NO_THROW(kkt_residuals(indefinite, invalid));
}

TEST(GoldfarbIdnaniInputTest, MismatchedSizesThrow) {
  GoldfarbIdnaniSolver solver;
  const QpProblem base = identity_problem(3, Vector::Zero(3));
  auto message = [&](const QpProblem& problem) {
    try {
      solver.solve(problem);
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string("no exception");
  };
  QpProblem hessian = base;
  hessian.hessian = Matrix::Identity(2, 2);
  EXPECT_NE(message(hessian).find("hessian"), std::string::npos);

  QpProblem eq_cols = base;
  eq_cols.eq_matrix = Matrix::Ones(1, 2);
  eq_cols.eq_vector = Vector::Ones(1);
  EXPECT_NE(message(eq_cols).find("eq_matrix has 2 columns"), std::string::npos);

  QpProblem ineq_rows = base;
  ineq_rows.ineq_matrix = Matrix::Ones(2, 3);
  ineq_rows.ineq_vector = Vector::Ones(3);
  EXPECT_NE(message(ineq_rows).find("ineq_matrix has 2 rows but ineq_vector has 3"),
            std::string::npos);

  EXPECT_THROW(GoldfarbIdnaniSolver(QpSettings{.max_iterations = -1}), std::invalid_argument);
  EXPECT_THROW(GoldfarbIdnaniSolver(QpSettings{.tolerance = 0.0}), std::invalid_argument);

  QpSolution wrong;
  wrong.x = Vector::Zero(2);
  EXPECT_THROW(kkt_residuals(base, wrong), std::invalid_argument);
}

TEST(KktResidualsTest, DetectsEachKindOfError) {
  // min ½‖x‖² − x₀ s.t. x₁ = 1, x₀ ≤ 0.5: x = (0.5, 1), λ = 1, μ = 0.5.
  QpProblem problem = identity_problem(2, Vector2(-1.0, 0.0));
  problem.eq_matrix = (Matrix(1, 2) << 0, 1).finished();
  problem.eq_vector = Vector::Constant(1, 1.0);
  problem.ineq_matrix = (Matrix(1, 2) << -1, 0).finished();
  problem.ineq_vector = Vector::Constant(1, -0.5);
  QpSolution exact;
  exact.x = Vector2(0.5, 1.0);
  exact.eq_multipliers = Vector::Constant(1, 1.0);
  exact.ineq_multipliers = Vector::Constant(1, 0.5);
  EXPECT_EQ(kkt_residuals(problem, exact).max(), 0.0);
  EXPECT_EQ(kkt_residuals(problem, GoldfarbIdnaniSolver().solve(problem)).max(), 0.0);

  QpSolution moved = exact;
  moved.x[0] = 0.6;  // violates x₀ ≤ 0.5 by 0.1 on a row scale of 1
  const KktResiduals moved_r = kkt_residuals(problem, moved);
  EXPECT_NEAR(moved_r.inequality, 0.1, 1e-15);
  EXPECT_GT(moved_r.stationarity, 0.05);

  QpSolution off_plane = exact;
  off_plane.x[1] = 1.2;
  EXPECT_NEAR(kkt_residuals(problem, off_plane).equality, 0.2 / 1.2, 1e-15);

  QpSolution negative = exact;
  negative.ineq_multipliers[0] = -0.5;
  EXPECT_GT(kkt_residuals(problem, negative).dual_feasibility, 0.1);

  QpSolution slack_force = exact;  // a multiplier on a row that is not tight
  slack_force.x[0] = 0.0;
  const KktResiduals slack_r = kkt_residuals(problem, slack_force);
  EXPECT_GT(slack_r.complementarity, 0.1);

  // Scale invariance: scaling the objective, a row with its bound, leaves the residuals alone.
  QpProblem scaled = problem;
  scaled.hessian *= 1e6;
  scaled.gradient *= 1e6;
  scaled.ineq_matrix *= 1e-3;
  scaled.ineq_vector *= 1e-3;
  QpSolution scaled_moved = moved;
  scaled_moved.eq_multipliers *= 1e6;
  scaled_moved.ineq_multipliers *= 1e9;
  EXPECT_NEAR(kkt_residuals(scaled, scaled_moved).max(), moved_r.max(), 1e-12);
}

TEST(GoldfarbIdnaniBoundsTest, SimpleBoundsAndTheirMultipliers) {
  // min ½‖x‖² − x₀ + 2x₁ s.t. x₀ ≤ 0.5, x₁ ≥ 0, x₂ free, −1 ≤ x₂ ≤ 1: x = (0.5, 0, 0),
  // z_u0 = 0.5, z_l1 = 2.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  QpProblem problem = identity_problem(3, Vector3(-1.0, 2.0, 0.0));
  problem.lower = Vector3(-kInf, 0.0, -1.0);
  problem.upper = Vector3(0.5, kInf, 1.0);
  const QpSolution solution = GoldfarbIdnaniSolver().solve(problem);
  expect_optimal(problem, solution);
  EXPECT_LT(relative_difference(solution.x, Vector3(0.5, 0.0, 0.0)), 1e-15);
  EXPECT_NEAR(solution.upper_multipliers[0], 0.5, 1e-15);
  EXPECT_NEAR(solution.lower_multipliers[1], 2.0, 1e-15);
  EXPECT_EQ(solution.lower_multipliers[0], 0.0);
  EXPECT_EQ(solution.upper_multipliers[2], 0.0);
  EXPECT_EQ(solution.ineq_multipliers.size(), 0);
  // Numbered after the q = 0 rows: lower bound of x₁ is 0 + 1, upper bound of x₀ is 0 + 3 + 0.
  EXPECT_EQ(solution.active_inequalities, (std::vector<Index>{1, 3}));
  EXPECT_EQ(lower_bound_index(problem, 1), 1);
  EXPECT_EQ(upper_bound_index(problem, 0), 3);
}

TEST(GoldfarbIdnaniBoundsTest, RandomProblemsMatchTheBoundsWrittenAsRows) {
  Random rng(21);
  GoldfarbIdnaniSolver solver;
  int active_bounds = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Index n = rng.integer(1, 40);
    const Index p = rng.integer(0, std::min<Index>(3, n - 1));
    const Index q = rng.integer(0, 2 * n);
    Planted planted = planted_problem(n, p, q, trial % 2 == 0, rng);
    planted.problem.gradient = 3.0 * rng.normal_vector(n);  // pushes x against the bounds
    const Bounded bounded = with_random_bounds(planted.problem, planted.optimum, rng);
    SCOPED_TRACE("trial " + std::to_string(trial) + ", n " + std::to_string(n));
    const QpSolution with_bounds = solver.solve(bounded.problem);
    const QpSolution as_rows = solver.solve(bounded.rows);
    expect_optimal(bounded.problem, with_bounds);
    expect_optimal(bounded.rows, as_rows);
    expect_bounds_hold(bounded.problem, with_bounds);
    EXPECT_LT(relative_difference(with_bounds.x, as_rows.x), 1e-9);
    EXPECT_NEAR(with_bounds.objective, as_rows.objective, 1e-9 * std::max(1.0, std::abs(as_rows.objective)));
    // The bound multipliers are those of the rows, in the same stationarity equation.
    const Vector row_force = bounded.rows.ineq_matrix.bottomRows(bounded.rows.num_inequalities() - q).transpose() *
                             as_rows.ineq_multipliers.tail(bounded.rows.num_inequalities() - q);
    const Vector bound_force = with_bounds.lower_multipliers - with_bounds.upper_multipliers;
    EXPECT_LT((bound_force - row_force).lpNorm<Eigen::Infinity>(),
              1e-7 * std::max(1.0, row_force.lpNorm<Eigen::Infinity>()));
    for (const Index i : with_bounds.active_inequalities) active_bounds += i >= q;

    // Its active set, bounds included, is a warm start that finds the same optimum.
    const QpSolution warm = solver.solve(bounded.problem, with_bounds.active_inequalities);
    expect_optimal(bounded.problem, warm);
    EXPECT_LT(relative_difference(warm.x, with_bounds.x), 1e-12);
    EXPECT_LE(warm.iterations, with_bounds.iterations);
  }
  EXPECT_GT(active_bounds, 1000) << "the cases exercise active bounds";
}

TEST(GoldfarbIdnaniBoundsTest, ControllerShapeWithBoundsMatchesTheRows) {
  Random rng(14);
  ControllerShape shape = controller_problem(rng);
  // The same problem with its 2·160 box rows as bounds and slack ≥ 0 as a bound.
  QpProblem bounded = shape.problem;
  constexpr Index kInputs = 160;
  const Index box_rows = 2 * kInputs;
  bounded.lower = Vector::Constant(192, -std::numeric_limits<double>::infinity());
  bounded.upper = Vector::Constant(192, std::numeric_limits<double>::infinity());
  bounded.lower.head(kInputs) = shape.lower;
  bounded.upper.head(kInputs) = shape.upper;
  bounded.lower.tail(32).setZero();
  bounded.ineq_matrix = shape.problem.ineq_matrix.bottomRows(32);
  bounded.ineq_vector = shape.problem.ineq_vector.tail(32);
  ASSERT_EQ(shape.problem.ineq_matrix.rows(), box_rows + 64);

  GoldfarbIdnaniSolver solver;
  QpSolution rows, bounds, warm;
  solver.solve(shape.problem, {}, rows);
  solver.solve(bounded, {}, bounds);
  expect_optimal(shape.problem, rows);
  expect_optimal(bounded, bounds);
  expect_bounds_hold(bounded, bounds);
  EXPECT_LT(relative_difference(bounds.x, rows.x), 1e-12);
  for (int step = 0; step < 10; ++step) {
    const std::vector<Index> previous = bounds.active_inequalities;
    const Vector change = 0.02 * rng.normal_vector(kInputs);
    shape.problem.gradient.head(kInputs) += change;
    bounded.gradient.head(kInputs) += change;
    solver.solve(shape.problem, {}, rows);
    solver.solve(bounded, previous, warm);
    solver.solve(bounded, {}, bounds);
    expect_optimal(bounded, warm);
    EXPECT_LT(relative_difference(warm.x, rows.x), 1e-12);
    EXPECT_LT(relative_difference(bounds.x, rows.x), 1e-12);
    EXPECT_LT(warm.iterations, bounds.iterations);
  }
}

TEST(GoldfarbIdnaniBoundsTest, CrossedBoundsAreInfeasibleAndBadOnesInvalid) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  GoldfarbIdnaniSolver solver;
  QpProblem crossed = identity_problem(2, Vector2(1.0, -1.0));
  crossed.lower = Vector2(0.0, 1.0);
  crossed.upper = Vector2(1.0, 0.5);
  EXPECT_EQ(solver.solve(crossed).status, QpStatus::Infeasible);

  // A bound against a row: x₀ ≥ 1 and x₀ + x₁ ≤ 0 with x₁ ≤ −2 is fine, with x₁ ≥ 0 infeasible.
  QpProblem against_row = identity_problem(2, Vector2::Zero());
  against_row.ineq_matrix = (Matrix(1, 2) << -1, -1).finished();
  against_row.ineq_vector = Vector::Zero(1);
  against_row.lower = Vector2(1.0, -kInf);
  against_row.upper = Vector2(kInf, -2.0);
  const QpSolution fine = solver.solve(against_row);
  expect_optimal(against_row, fine);
  EXPECT_LT(relative_difference(fine.x, Vector2(1.0, -2.0)), 1e-15);
  against_row.lower[1] = 0.0;
  against_row.upper[1] = kInf;
  EXPECT_EQ(solver.solve(against_row).status, QpStatus::Infeasible);

  for (const auto& [lower, upper] : {std::pair{std::numeric_limits<double>::quiet_NaN(), 1.0},
                                     std::pair{kInf, kInf}, std::pair{0.0, -kInf}}) {
    QpProblem bad = identity_problem(2, Vector2(1.0, -1.0));
    bad.lower = Vector2(0.0, lower);
    bad.upper = Vector2(1.0, upper);
    const QpSolution invalid = solver.solve(bad);
    EXPECT_EQ(invalid.status, QpStatus::InvalidInput) << lower << " " << upper;
    EXPECT_EQ(invalid.lower_multipliers.size(), 2);
  }

  QpProblem short_bounds = identity_problem(3, Vector::Zero(3));
  short_bounds.upper = Vector::Zero(2);
  try {
    solver.solve(short_bounds);
    ADD_FAILURE() << "accepted 2 upper bounds for 3 variables";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("upper has 2 entries"), std::string::npos) << error.what();
  }
}

TEST(KktResidualsTest, BoundsCountAsRows) {
  // min ½‖x‖² − x₀ s.t. x₀ ≤ 0.5 as a bound: x = (0.5, 0), z_u0 = 0.5.
  QpProblem problem = identity_problem(2, Vector2(-1.0, 0.0));
  problem.upper = Vector2(0.5, std::numeric_limits<double>::infinity());
  QpSolution exact;
  exact.x = Vector2(0.5, 0.0);
  exact.eq_multipliers.resize(0);
  exact.ineq_multipliers.resize(0);
  exact.lower_multipliers = Vector2::Zero();
  exact.upper_multipliers = Vector2(0.5, 0.0);
  EXPECT_EQ(kkt_residuals(problem, exact).max(), 0.0);

  QpSolution moved = exact;
  moved.x[0] = 0.6;  // violates the bound by 0.1 on a scale of 0.6
  EXPECT_NEAR(kkt_residuals(problem, moved).inequality, 0.1 / 0.6, 1e-15);
  QpSolution unbalanced = exact;
  unbalanced.upper_multipliers[0] = 0.0;  // Hx + g = (−0.5, 0) against G = ‖g‖ = 1
  EXPECT_NEAR(kkt_residuals(problem, unbalanced).stationarity, 0.5, 1e-15);
  QpSolution negative = exact;
  negative.upper_multipliers[0] = -0.5;
  EXPECT_GT(kkt_residuals(problem, negative).dual_feasibility, 0.1);
  QpSolution slack_force = exact;  // a multiplier on a bound that is not tight
  slack_force.x[0] = 0.0;
  EXPECT_GT(kkt_residuals(problem, slack_force).complementarity, 0.1);
}

}  // namespace
}  // namespace stealthcov::qp
