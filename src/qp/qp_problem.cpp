#include "stealthcov/qp/qp_problem.hpp"

#include <stdexcept>
#include <string>
#include <utility>

namespace stealthcov::qp {
namespace {

// Messages are built only on failure, so that a valid problem costs no allocation.
[[noreturn]] void fail(const std::string& what) {
  throw std::invalid_argument("QpProblem: " + what);
}

void check_block(const Matrix& matrix, const Vector& vector, Index n, const char* matrix_name,
                 const char* vector_name) {
  if (vector.size() == 0 && matrix.rows() == 0) return;
  if (matrix.rows() != vector.size()) {
    fail(std::string(matrix_name) + " has " + std::to_string(matrix.rows()) + " rows but " +
         vector_name + " has " + std::to_string(vector.size()) + " entries");
  }
  if (matrix.cols() != n) {
    fail(std::string(matrix_name) + " has " + std::to_string(matrix.cols()) +
         " columns, expected num_variables = " + std::to_string(n));
  }
}

}  // namespace

void check_dimensions(const QpProblem& problem) {
  const Index n = problem.num_variables();
  if (problem.hessian.rows() != n || problem.hessian.cols() != n) {
    fail("hessian is " + std::to_string(problem.hessian.rows()) + "x" +
         std::to_string(problem.hessian.cols()) + ", expected num_variables = " +
         std::to_string(n) + " (the size of gradient) square");
  }
  check_block(problem.eq_matrix, problem.eq_vector, n, "eq_matrix", "eq_vector");
  check_block(problem.ineq_matrix, problem.ineq_vector, n, "ineq_matrix", "ineq_vector");
  for (const auto& [bound, name] : {std::pair{&problem.lower, "lower"}, std::pair{&problem.upper, "upper"}}) {
    if (bound->size() != 0 && bound->size() != n) {
      fail(std::string(name) + " has " + std::to_string(bound->size()) +
           " entries, expected 0 or num_variables = " + std::to_string(n));
    }
  }
}

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::Optimal: return "Optimal";
    case QpStatus::Infeasible: return "Infeasible";
    case QpStatus::IterationLimit: return "IterationLimit";
    case QpStatus::InvalidInput: return "InvalidInput";
  }
  return "Unknown";
}

}  // namespace stealthcov::qp
