#pragma once
// The straightforward evaluation of step 2 of SPEC section 8: per cell, per drone, in double
// precision, straight from the single-cell definitions of sensing.hpp, with no factoring. It is
// the reference the fast CoverageEvaluator is tested and benchmarked against.
#include <vector>

#include "stealthcov/core/coverage.hpp"

namespace stealthcov::core {

// phi holds m values in cell order; when advance_dt > 0 it is replaced by its exact update.
void evaluate_coverage_reference(const CellGrid& grid, const CoverageParams& params,
                                 const Swarm& swarm, const AveragePose& average,
                                 std::vector<double>& phi, double advance_dt,
                                 CoverageEvaluation& out);

}  // namespace stealthcov::core
