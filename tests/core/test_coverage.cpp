#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <limits>
#include <random>

#include "stealthcov/core/controller.hpp"
#include "stealthcov/core/coverage.hpp"
#include "stealthcov/core/fast_exp.hpp"
#include "stealthcov/core/geometry.hpp"
#include "stealthcov/core/reference_coverage.hpp"
#include "stealthcov/core/sensing.hpp"

#include "test_grids.hpp"

namespace stealthcov::core {
namespace {

using test_support::medium_grid;
using test_support::small_grid;

Swarm random_swarm(std::mt19937_64& rng, int n) {
  std::uniform_real_distribution<double> xy(-2.0, 2.0), z(2.0, 2.4), yaw(-3.14, 3.14), pitch(0.6, 1.5);
  std::vector<Vector5> poses;
  for (int i = 0; i < n; ++i) {
    Vector5 pose;
    pose << xy(rng), xy(rng), z(rng), yaw(rng), pitch(rng);
    poses.push_back(pose);
  }
  return Swarm::from_poses(poses);
}

ImportanceField random_field(std::mt19937_64& rng, std::int64_t m) {
  ImportanceField field(m, 0.0);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (float& value : field.values) value = unit(rng);
  return field;
}

std::vector<double> as_double(const ImportanceField& field) {
  return {field.values.begin(), field.values.end()};
}

void expect_relative(double actual, double expected, double tolerance, const char* what) {
  EXPECT_LE(std::abs(actual - expected), tolerance * std::max(std::abs(expected), 1e-300)) << what;
}

TEST(Coverage, FactoredEvaluationEqualsPerCellReference) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(3);
  for (ObserverRule observer : {ObserverRule::Best, ObserverRule::PaperLiteral}) {
    CoverageParams params;
    params.importance.observer = observer;
    params.evaluation.culling = false;
    CoverageEvaluator evaluator(grid, params);
    for (int trial = 0; trial < 10; ++trial) {
      const Swarm swarm = random_swarm(rng, 1 + trial % 4);
      const AveragePose average = average_pose(swarm);
      ImportanceField phi = random_field(rng, grid.num_cells());
      std::vector<double> phi_reference = as_double(phi);
      CoverageEvaluation fast, reference;
      evaluator.evaluate(swarm, average, phi, 0.05, fast);
      evaluate_coverage_reference(grid, params, swarm, average, phi_reference, 0.05, reference);

      expect_relative(fast.cost, reference.cost, 1e-12, "J");
      expect_relative(fast.cost_rate, reference.cost_rate, 1e-10, "Jdot");
      ASSERT_EQ(fast.drones.size(), reference.drones.size());
      for (std::size_t i = 0; i < fast.drones.size(); ++i) {
        EXPECT_EQ(fast.drones[i].cells, reference.drones[i].cells);
        expect_relative(fast.drones[i].b, reference.drones[i].b, 1e-10, "b");
        expect_relative(fast.drones[i].c, reference.drones[i].c, 1e-10, "c");
        EXPECT_LE((fast.drones[i].beta - reference.drones[i].beta).norm(),
                  1e-10 * reference.drones[i].beta.norm() + 1e-300)
            << "beta of drone " << i;
      }
      for (std::size_t j = 0; j < phi.values.size(); ++j) {
        ASSERT_NEAR(phi.values[j], phi_reference[j], 1e-6) << "phi after the update, cell " << j;
      }
    }
  }
}

Swarm spread_swarm(std::mt19937_64& rng, int n, double half_width) {
  std::uniform_real_distribution<double> xy(-half_width, half_width), z(2.0, 2.4), yaw(-3.14, 3.14),
      pitch(0.5, 1.57);
  std::vector<Vector5> poses;
  for (int i = 0; i < n; ++i) poses.push_back((Vector5() << xy(rng), xy(rng), z(rng), yaw(rng), pitch(rng)).finished());
  return Swarm::from_poses(poses);
}

void expect_same_evaluation(const CoverageEvaluation& a, const CoverageEvaluation& b, double tolerance) {
  expect_relative(a.cost, b.cost, tolerance, "J");
  expect_relative(a.cost_rate, b.cost_rate, tolerance, "Jdot");
  ASSERT_EQ(a.drones.size(), b.drones.size());
  for (std::size_t i = 0; i < a.drones.size(); ++i) {
    EXPECT_EQ(a.drones[i].cells, b.drones[i].cells) << "drone " << i;
    expect_relative(a.drones[i].cost, b.drones[i].cost, tolerance, "J_i");
    expect_relative(a.drones[i].b, b.drones[i].b, tolerance, "b");
    expect_relative(a.drones[i].c, b.drones[i].c, tolerance, "c");
    EXPECT_LE((a.drones[i].beta - b.drones[i].beta).norm(), tolerance * b.drones[i].beta.norm())
        << "beta of drone " << i;
  }
}

// The culling bound of EvaluationParams: skipping cells with f1, f2 < ε changes J, b, β and c
// by less than 1e−9 relative, at small and medium scale, over ten steps of φ updates.
TEST(Coverage, CullingStaysWithinItsBound) {
  std::mt19937_64 rng(17);
  for (const GridSpec& spec : {small_grid(), medium_grid()}) {
    const CellGrid grid(spec);
    CoverageParams culled_params, full_params;
    full_params.evaluation.culling = false;
    CoverageEvaluator culled(grid, culled_params), full(grid, full_params);
    for (int trial = 0; trial < 4; ++trial) {
      const Swarm swarm = spread_swarm(rng, 2 + 2 * trial, spec.hi.x());
      const AveragePose average = average_pose(swarm);
      ImportanceField phi_culled = random_field(rng, grid.num_cells());
      ImportanceField phi_full = phi_culled;
      CoverageEvaluation a, b;
      for (int step = 0; step < 10; ++step) {
        culled.evaluate(swarm, average, phi_culled, 0.05, a);
        full.evaluate(swarm, average, phi_full, 0.05, b);
        expect_same_evaluation(a, b, 1e-9);
      }
      if (spec.cell_size == medium_grid().cell_size) {
        EXPECT_LT(culled.statistics().positions_active, full.statistics().positions_active)
            << "culling skipped nothing: the test would not test it";
      }
      for (std::size_t j = 0; j < phi_full.values.size(); ++j) {
        ASSERT_NEAR(phi_culled.values[j], phi_full.values[j], 1e-7) << "cell " << j;
      }
    }
  }
}

// The work counters count each kernel's sweeps: without culling every position is active, each
// drone a viewer under the paper's literal rule (all compete), each position summed once per owner
// over nd padded to 8; with culling, positions where only the partition matters count their
// owners' bins instead.
TEST(Coverage, WorkCountersCountEachKernelsSweeps) {
  const CellGrid grid(medium_grid());
  const std::int64_t positions = grid.num_positions();
  const std::int64_t nd = grid.num_directions(), padded_nd = (nd + 7) / 8 * 8;
  std::mt19937_64 rng(29);
  const Swarm swarm = spread_swarm(rng, 3, medium_grid().hi.x());
  const AveragePose average = average_pose(swarm);
  ImportanceField phi = random_field(rng, grid.num_cells());
  CoverageEvaluation evaluation;

  CoverageParams literal;
  literal.importance.observer = ObserverRule::PaperLiteral;
  literal.evaluation.culling = false;
  CoverageEvaluator every_drone(grid, literal);
  every_drone.evaluate(swarm, average, phi, 0.0, evaluation);
  const EvaluationStatistics& all = every_drone.statistics();
  // The owners of each position from the per-cell exponents (errata E5: argmax, ties to the
  // lowest index), independently of the pass.
  std::int64_t owners = 0;
  for (int ix = 0; ix < grid.nx(); ++ix) {
    for (int iy = 0; iy < grid.ny(); ++iy) {
      for (int iz = 0; iz < grid.nz(); ++iz) {
        std::vector<bool> owns(3, false);
        for (int b = 0; b < grid.num_directions(); ++b) {
          int best = 0;
          double best_exponent = -std::numeric_limits<double>::infinity();
          for (int i = 0; i < 3; ++i) {
            const double e = sensing_f1_exponent(literal.sensing, swarm.position(i), swarm.axis(i),
                                                 grid.position_center(ix, iy, iz), grid.direction(b));
            if (e > best_exponent) best = i, best_exponent = e;
          }
          owns[static_cast<std::size_t>(best)] = true;
        }
        owners += std::count(owns.begin(), owns.end(), true);
      }
    }
  }
  EXPECT_EQ(all.positions_active, positions);
  EXPECT_EQ(all.bins_folded, positions * 3 * padded_nd);
  EXPECT_GT(owners, positions) << "no position has two owners: the test would not test it";
  EXPECT_EQ(all.bins_summed, owners * padded_nd);
  EXPECT_EQ(all.bins_counted, 0);

  CoverageEvaluator culled(grid, CoverageParams{});
  culled.evaluate(swarm, average, phi, 0.0, evaluation);
  const EvaluationStatistics& some = culled.statistics();
  ASSERT_GT(some.positions_partition_only, 0) << "no partition-only position: the test would not test it";
  EXPECT_EQ(some.bins_counted % nd, 0);
  EXPECT_GE(some.bins_counted, some.positions_partition_only * nd);
  EXPECT_LT(some.bins_folded, all.bins_folded);
  EXPECT_GE(some.bins_summed, some.positions_active * padded_nd);
}

// The controller's U in each stealth mode from two evaluations of one state, within 1e−5 relative.
// A row that cannot be met has its right-hand side bounded (controller.cpp), which leaves the
// components of u_ai along small |β̂_k| unsaturated, with a gain w_s·s ≲ 3e3 on the rows' rounding
// (φ is float in the fast pass): 1e−5 relative, where 1e−6 was enough while slacks of 1e8
// saturated every component. Returns how many of the modes' reference U are not zero.
int expect_same_inputs(const Swarm& swarm, const AveragePose& average, const CoverageEvaluation& fast,
                       const CoverageEvaluation& reference) {
  const VirtualDrone virtual_drone = VirtualDrone::from_average(average);
  int moving = 0;
  for (StealthMode mode : {StealthMode::Off, StealthMode::Paper, StealthMode::Exact}) {
    const StealthController controller{ControllerParams{}};
    ControllerData on_fast = controller.create_data(swarm.size());
    ControllerData on_reference = controller.create_data(swarm.size());
    controller.compute(on_fast, swarm, average, virtual_drone, Vector5::Zero(), fast, mode);
    controller.compute(on_reference, swarm, average, virtual_drone, Vector5::Zero(), reference, mode);
    const Vector u_fast = on_fast.decision.total_input();
    const Vector u_reference = on_reference.decision.total_input();
    EXPECT_LE((u_fast - u_reference).norm(), 1e-5 * u_reference.norm()) << "U, mode " << static_cast<int>(mode);
    moving += u_reference.norm() > 0.0;
  }
  return moving;
}

// The fast path (culling on, threads) against the per-cell double-precision reference: J, b, β, c
// at random states and φ after 10 steps agree to 1e−6 relative, the controller's U to 1e−5.
TEST(Coverage, FastPathEqualsReferenceOverSteps) {
  std::mt19937_64 rng(23);
  int inputs_compared = 0;
  for (const GridSpec& spec : {small_grid(), medium_grid()}) {
    const CellGrid grid(spec);
    for (int threads : {1, 2}) {
      CoverageParams params;
      params.evaluation.threads = threads;
      params.performance.gamma = 5e-3;  // demanding, so that the rows bind and U ≠ 0
      CoverageEvaluator evaluator(grid, params);
      const Swarm swarm = spread_swarm(rng, 3 + threads, spec.hi.x());
      const AveragePose average = average_pose(swarm);
      ImportanceField phi = random_field(rng, grid.num_cells());
      std::vector<double> phi_reference = as_double(phi);
      CoverageEvaluation fast, reference;
      for (int step = 0; step < 10; ++step) {
        evaluator.evaluate(swarm, average, phi, 0.05, fast);
        evaluate_coverage_reference(grid, params, swarm, average, phi_reference, 0.05, reference);
        expect_same_evaluation(fast, reference, 1e-6);
      }
      double worst = 0.0;
      for (std::size_t j = 0; j < phi.values.size(); ++j) {
        worst = std::max(worst, std::abs(phi.values[j] - phi_reference[j]) / std::max(phi_reference[j], 1e-3));
      }
      EXPECT_LT(worst, 1e-6) << "φ after 10 steps, " << threads << " thread(s)";

      inputs_compared += expect_same_inputs(swarm, average, fast, reference);
    }
  }
  EXPECT_GE(inputs_compared, 6) << "the rows should move the drones in most cases";
}

// Each tile is summed by one thread and tiles are added in order: 1 and 2 threads agree exactly,
// in double and in the float lanes.
TEST(Coverage, ResultsDoNotDependOnTheThreadCount) {
  const CellGrid grid(medium_grid());
  std::mt19937_64 rng(29);
  for (bool float_lanes : {false, true}) {
    SCOPED_TRACE(float_lanes ? "float lanes" : "double");
    const Swarm swarm = spread_swarm(rng, 5, 4.0);
    const AveragePose average = average_pose(swarm);
    CoverageParams one, two;
    one.evaluation.threads = 1;
    two.evaluation.threads = 2;
    one.evaluation.float_lanes = two.evaluation.float_lanes = float_lanes;
    CoverageEvaluator single(grid, one), dual(grid, two);
    ImportanceField phi_single = random_field(rng, grid.num_cells());
    ImportanceField phi_dual = phi_single;
    CoverageEvaluation a, b;
    for (int step = 0; step < 5; ++step) {
      single.evaluate(swarm, average, phi_single, 0.05, a);
      dual.evaluate(swarm, average, phi_dual, 0.05, b);
    }
    expect_same_evaluation(a, b, 0.0);
    EXPECT_EQ(phi_single.values, phi_dual.values);
  }
}

TEST(Coverage, PartitionCoversEveryCellOnceAndCostsAddUp) {
  const CellGrid grid(small_grid());
  std::mt19937_64 rng(5);
  CoverageEvaluator evaluator(grid, CoverageParams{});
  const Swarm swarm = random_swarm(rng, 3);
  ImportanceField phi = random_field(rng, grid.num_cells());
  CoverageEvaluation out;
  evaluator.evaluate(swarm, average_pose(swarm), phi, 0.0, out);
  std::int64_t cells = 0;
  double cost = 0.0;
  for (const DroneCoverage& drone : out.drones) {
    cells += drone.cells;
    cost += drone.cost;
  }
  EXPECT_EQ(cells, grid.num_cells());
  EXPECT_NEAR(cost, phi.mean(), 1e-12);
  EXPECT_NEAR(out.cost, phi.mean(), 1e-12);
}

// Errata E5: in a 28 m room with the drones in one corner, f1 underflows to 0 for every drone over
// most of the room. Comparing f1 values there hands all of it to drone 0; the partition on the
// exponent (ties to the lowest index) is the generalised Voronoi partition it is in exact
// arithmetic. The fast pass and the reference agree with a direct per-cell argmax of ln f1.
TEST(Coverage, PartitionOnTheExponentSurvivesUnderflowInALargeRoom) {
  GridSpec spec;
  spec.lo = Vector3(-14.0, -14.0, 0.4);
  spec.hi = Vector3(14.0, 14.0, 1.2);
  spec.cell_size = 0.8;
  spec.num_yaw_bins = 7;
  spec.num_pitch_bins = 3;
  const CellGrid grid(spec);
  const Swarm swarm = Swarm::from_poses({(Vector5() << -12.0, -12.0, 2.2, 0.8, 1.2).finished(),
                                         (Vector5() << -10.0, -12.5, 2.3, 2.0, 1.0).finished(),
                                         (Vector5() << -12.5, -9.5, 2.1, -1.0, 1.4).finished()});
  const AveragePose average = average_pose(swarm);
  const CoverageParams params;
  const Index n = swarm.size();

  std::vector<std::int64_t> by_exponent(n, 0), by_value(n, 0);
  std::int64_t underflowed = 0;
  for (std::int64_t position = 0; position < grid.num_positions(); ++position) {
    const Vector3 q = grid.position_center(position);
    for (int b = 0; b < grid.num_directions(); ++b) {
      const Vector3& d = grid.direction(b);
      Index best_exponent = 0, best_value = 0;
      double top_exponent = -std::numeric_limits<double>::infinity(), top_value = -1.0;
      for (Index i = 0; i < n; ++i) {
        const double e = sensing_f1_exponent(params.sensing, swarm.position(i), swarm.axis(i), q, d);
        const double f1 = sensing_f1(params.sensing, swarm.position(i), swarm.axis(i), q, d);
        if (e > top_exponent) top_exponent = e, best_exponent = i;
        if (f1 > top_value) top_value = f1, best_value = i;
      }
      ++by_exponent[best_exponent];
      ++by_value[best_value];
      underflowed += top_value == 0.0;
    }
  }
  const double m = static_cast<double>(grid.num_cells());
  EXPECT_GT(underflowed / m, 0.5) << "the case this test is about: f1 = 0 for every drone";
  EXPECT_GT(by_value[0] / m, 0.6) << "comparing values gives drone 0 every unseen cell";
  EXPECT_LT(by_exponent[0] / m, 0.3) << "comparing exponents, the far cells go to the nearest drones";
  std::cout << "drone 0's share: " << by_value[0] / m << " comparing f1, " << by_exponent[0] / m
            << " comparing exponents; f1 underflows in " << underflowed / m << " of the cells\n";

  ImportanceField phi(grid.num_cells(), 1.0);
  std::vector<double> phi_reference(static_cast<std::size_t>(grid.num_cells()), 1.0);
  CoverageEvaluator evaluator(grid, params);
  CoverageEvaluation fast, reference;
  evaluator.evaluate(swarm, average, phi, 0.05, fast);
  evaluate_coverage_reference(grid, params, swarm, average, phi_reference, 0.05, reference);
  for (Index i = 0; i < n; ++i) {
    EXPECT_EQ(fast.drones[static_cast<std::size_t>(i)].cells, by_exponent[i]) << "fast pass, drone " << i;
    EXPECT_EQ(reference.drones[static_cast<std::size_t>(i)].cells, by_exponent[i]) << "reference, drone " << i;
  }
  expect_same_evaluation(fast, reference, 1e-9);
}

// β_i is the derivative of b_i with the partition and ḡ held: b_i(g_i) = −(1/m) Σ_{j∈V_i} φ̇_j
// with k_j = f2_j − f1(g_i, h_j). Differentiate that numerically, cell by cell.
TEST(Coverage, BetaMatchesFiniteDifferencesOfB) {
  const CellGrid grid(small_grid());
  const CoverageParams params;
  CoverageEvaluator evaluator(grid, params);
  std::mt19937_64 rng(11);
  int checked = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const Swarm swarm = random_swarm(rng, 3);
    const AveragePose average = average_pose(swarm);
    ImportanceField phi = random_field(rng, grid.num_cells());
    CoverageEvaluation out;
    evaluator.evaluate(swarm, average, phi, 0.0, out);

    // Owner and f2 of every cell at the evaluated state.
    std::vector<Index> owner;
    std::vector<double> f2;
    for (std::int64_t position = 0; position < grid.num_positions(); ++position) {
      const Vector3 q = grid.position_center(position);
      for (int b = 0; b < grid.num_directions(); ++b) {
        const Vector3& d = grid.direction(b);
        Index best = 0;
        double best_f1 = -1.0;
        for (Index i = 0; i < swarm.size(); ++i) {
          const double f1 = sensing_f1(params.sensing, swarm.position(i), swarm.axis(i), q, d);
          if (f1 > best_f1) best_f1 = f1, best = i;
        }
        owner.push_back(best);
        f2.push_back(sensing_f2(params.sensing, average.position, average.axis, q, d));
      }
    }
    const double m = static_cast<double>(grid.num_cells());
    const auto frozen_b = [&](Index i, const Vector5& pose) {
      double sum = 0.0;
      std::size_t j = 0;
      for (std::int64_t position = 0; position < grid.num_positions(); ++position) {
        const Vector3 q = grid.position_center(position);
        for (int b = 0; b < grid.num_directions(); ++b, ++j) {
          if (owner[j] != i) continue;
          const double f1 = sensing_f1(params.sensing, pose.head<3>(), optical_axis(pose[3], pose[4]),
                                       q, grid.direction(b));
          sum += importance_rate(params.importance.delta, f2[j] - f1, phi.values[j]);
        }
      }
      return -sum / m;
    };
    for (Index i = 0; i < swarm.size(); ++i) {
      const Vector5& beta = out.drones[static_cast<std::size_t>(i)].beta;
      if (beta.norm() == 0.0) continue;
      Vector5 numeric;
      for (int k = 0; k < 5; ++k) {
        const double eps = 1e-6;
        Vector5 plus = swarm.pose(i), minus = swarm.pose(i);
        plus[k] += eps;
        minus[k] -= eps;
        numeric[k] = (frozen_b(i, plus) - frozen_b(i, minus)) / (2 * eps);
      }
      EXPECT_LT((beta - numeric).norm(), 1e-6 * beta.norm()) << "trial " << trial << " drone " << i;
      ++checked;
    }
  }
  EXPECT_GE(checked, 12);
}

TEST(Coverage, DegenerateAverageHasNoVirtualView) {
  const CellGrid grid(small_grid());
  const CoverageParams params;
  CoverageEvaluator evaluator(grid, params);
  std::mt19937_64 rng(2);
  const Swarm swarm = random_swarm(rng, 2);
  AveragePose average = average_pose(swarm);
  average.degenerate = true;
  ImportanceField phi(grid.num_cells(), 1.0);
  std::vector<double> phi_reference = as_double(phi);
  CoverageEvaluation fast, reference;
  evaluator.evaluate(swarm, average, phi, 0.0, fast);
  evaluate_coverage_reference(grid, params, swarm, average, phi_reference, 0.0, reference);
  expect_relative(fast.cost_rate, reference.cost_rate, 1e-10, "Jdot");
  EXPECT_LT(fast.cost_rate, 0.0) << "with f2 = 0, k = −max f1 ≤ 0 and φ only falls";
}

// fast_exp against std::exp over the domains its callers use (exponents ≤ 0), at the relative
// errors fast_exp.hpp states, and 0 below the underflow thresholds.
TEST(FastExp, MatchesStdExpOverItsDomain) {
  double worst_double = 0.0, worst_float = 0.0;
  for (int i = 0; i <= 2000000; ++i) {
    const double x = -708.0 * i / 2000000.0;
    worst_double = std::max(worst_double, std::abs(fast_exp(x) / std::exp(x) - 1.0));
    const float xf = static_cast<float>(-87.0 * i / 2000000.0);
    const double exact = std::exp(static_cast<double>(xf));
    worst_float = std::max(worst_float, std::abs(static_cast<double>(fast_exp(xf)) / exact - 1.0));
  }
  std::cout << "fast_exp max relative error: double " << worst_double << ", float " << worst_float << '\n';
  EXPECT_LT(worst_double, 1e-14);
  EXPECT_LT(worst_float, 1.2e-7);
  EXPECT_EQ(fast_exp(0.0), 1.0);
  EXPECT_EQ(fast_exp(0.0f), 1.0f);
  EXPECT_EQ(fast_exp(-708.5), 0.0);
  EXPECT_EQ(fast_exp(-87.5f), 0.0f);
  EXPECT_EQ(fast_exp(-std::numeric_limits<double>::infinity()), 0.0);
  EXPECT_EQ(fast_exp(-std::numeric_limits<float>::infinity()), 0.0f);
}

// The float lanes (EvaluationParams::float_lanes) against the double per-cell reference at the
// tolerances of the controller's inputs: J 1e−6 (exact in fact: φ is read as stored), the rows b,
// c, β 1e−4 relative, U 1e−5, φ after 10 steps 1e−6, the partition exactly, with both observer rules.
TEST(Coverage, FloatLanesAgreeWithTheReference) {
  std::mt19937_64 rng(31);
  double worst_row = 0.0;
  int inputs_compared = 0;
  for (const GridSpec& spec : {small_grid(), medium_grid()}) {
    const CellGrid grid(spec);
    for (ObserverRule observer : {ObserverRule::Best, ObserverRule::PaperLiteral}) {
      CoverageParams params;
      params.evaluation.float_lanes = true;
      params.importance.observer = observer;
      params.performance.gamma = 5e-3;  // demanding, so that the rows bind and U ≠ 0
      CoverageEvaluator evaluator(grid, params);
      const Swarm swarm = spread_swarm(rng, 3, spec.hi.x());
      const AveragePose average = average_pose(swarm);
      ImportanceField phi = random_field(rng, grid.num_cells());
      std::vector<double> phi_reference = as_double(phi);
      CoverageEvaluation fast, reference;
      for (int step = 0; step < 10; ++step) {
        evaluator.evaluate(swarm, average, phi, 0.05, fast);
        evaluate_coverage_reference(grid, params, swarm, average, phi_reference, 0.05, reference);
        expect_relative(fast.cost, reference.cost, 1e-6, "J");
        ASSERT_EQ(fast.drones.size(), reference.drones.size());
        for (std::size_t i = 0; i < fast.drones.size(); ++i) {
          const DroneCoverage &a = fast.drones[i], &b = reference.drones[i];
          EXPECT_EQ(a.cells, b.cells) << "drone " << i;
          expect_relative(a.b, b.b, 1e-4, "b");
          expect_relative(a.c, b.c, 1e-4, "c");
          EXPECT_LE((a.beta - b.beta).norm(), 1e-4 * b.beta.norm()) << "beta of drone " << i;
          worst_row = std::max({worst_row, std::abs(a.b - b.b) / std::abs(b.b), std::abs(a.c - b.c) / std::abs(b.c),
                                (a.beta - b.beta).norm() / b.beta.norm()});
        }
      }
      double worst_phi = 0.0;
      for (std::size_t j = 0; j < phi.values.size(); ++j) {
        worst_phi = std::max(worst_phi, std::abs(phi.values[j] - phi_reference[j]));
      }
      EXPECT_LT(worst_phi, 1e-6) << "φ after 10 steps";

      inputs_compared += expect_same_inputs(swarm, average, fast, reference);
    }
  }
  std::cout << "float lanes: worst relative error of b, c, β over the random states " << worst_row << '\n';
  EXPECT_GE(inputs_compared, 6) << "the rows should move the drones in most cases";
}

// The float lanes against the double pass where they are most likely to part: owners that tie
// exactly (two drones at one pose) and nearly (mirror images across x = 0), a drone on a position's
// centre (closer than the minimum view distance), a room where most cells sit at or under ε and f1
// underflows, and culling off. The owners are decided on the same double exponents, so the
// partition is the same cell for cell; the sums agree at the rows' tolerance.
TEST(Coverage, FloatLanesAgreeWithTheDoublePassOnAdversarialStates) {
  const auto mirrored = [](const Vector5& pose) {
    return (Vector5() << -pose[0], pose[1], pose[2], 3.14159265358979 - pose[3], pose[4]).finished();
  };
  const Vector5 pose_a = (Vector5() << 1.1, -0.3, 2.2, 0.7, 1.1).finished();
  const Vector5 pose_b = (Vector5() << -0.4, 1.2, 2.3, -2.0, 0.9).finished();
  GridSpec large_room = small_grid();
  large_room.lo = Vector3(-14.0, -14.0, 0.4);
  large_room.hi = Vector3(14.0, 14.0, 1.2);
  large_room.cell_size = 0.8;
  const CellGrid small(small_grid()), medium(medium_grid()), large(large_room);
  const Vector3 centre = small.position_center(3, 4, 1);
  struct Case {
    const char* name;
    const CellGrid* grid;
    std::vector<Vector5> poses;
    bool culling;
  };
  const std::vector<Case> cases = {
      {"exact ties", &small, {pose_a, pose_a, pose_b}, true},
      {"mirror ties", &medium, {pose_a, mirrored(pose_a), pose_b, mirrored(pose_b)}, true},
      {"mirror ties, culling off", &small, {pose_a, mirrored(pose_a)}, false},
      {"drone on a position centre", &small, {(Vector5() << centre.x(), centre.y(), centre.z(), 0.3, 1.2).finished(), pose_b}, true},
      {"cells at and under ε", &large, {(Vector5() << -12.0, -12.0, 2.2, 0.8, 1.2).finished(),
                                        (Vector5() << -10.0, -12.5, 2.3, 2.0, 1.0).finished()}, true},
  };
  std::mt19937_64 rng(37);
  for (const Case& c : cases) {
    for (ObserverRule observer : {ObserverRule::Best, ObserverRule::PaperLiteral}) {
      CoverageParams double_params;
      double_params.importance.observer = observer;
      double_params.evaluation.culling = c.culling;
      CoverageParams float_params = double_params;
      float_params.evaluation.float_lanes = true;
      CoverageEvaluator in_double(*c.grid, double_params), in_float(*c.grid, float_params);
      const Swarm swarm = Swarm::from_poses(c.poses);
      const AveragePose average = average_pose(swarm);
      ImportanceField phi_double = random_field(rng, c.grid->num_cells());
      ImportanceField phi_float = phi_double;
      CoverageEvaluation a, b;
      for (int step = 0; step < 5; ++step) {
        in_float.evaluate(swarm, average, phi_float, 0.05, a);
        in_double.evaluate(swarm, average, phi_double, 0.05, b);
        SCOPED_TRACE(std::string(c.name) + (observer == ObserverRule::Best ? ", best" : ", paper literal"));
        expect_relative(a.cost, b.cost, 1e-6, "J");
        for (std::size_t i = 0; i < b.drones.size(); ++i) {
          EXPECT_EQ(a.drones[i].cells, b.drones[i].cells) << "drone " << i;
          expect_relative(a.drones[i].b, b.drones[i].b, 1e-4, "b");
          expect_relative(a.drones[i].c, b.drones[i].c, 1e-4, "c");
          EXPECT_LE((a.drones[i].beta - b.drones[i].beta).norm(), 1e-4 * b.drones[i].beta.norm()) << "beta of drone " << i;
        }
      }
      double worst_phi = 0.0;
      for (std::size_t j = 0; j < phi_float.values.size(); ++j) {
        worst_phi = std::max(worst_phi, static_cast<double>(std::abs(phi_float.values[j] - phi_double.values[j])));
      }
      EXPECT_LT(worst_phi, 1e-6) << c.name << ": φ after 5 steps";
    }
  }
}

TEST(Importance, ExactStepMatchesIntegratedOdeAndStaysInUnitInterval) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> k_dist(-1.0, 1.0), phi_dist(0.0, 1.0), dt_dist(0.0, 5.0);
  for (int trial = 0; trial < 500; ++trial) {
    const double delta = 0.5, k = k_dist(rng), phi = phi_dist(rng), dt = dt_dist(rng);
    double y = phi;
    const int substeps = 2000;
    const double h = dt / substeps;
    for (int s = 0; s < substeps; ++s) {
      const double k1 = importance_rate(delta, k, y);
      const double k2 = importance_rate(delta, k, y + 0.5 * h * k1);
      const double k3 = importance_rate(delta, k, y + 0.5 * h * k2);
      const double k4 = importance_rate(delta, k, y + h * k3);
      y += h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    const double exact = importance_step(delta, k, phi, dt);
    EXPECT_NEAR(exact, y, 1e-12);
    EXPECT_GE(exact, 0.0);
    EXPECT_LE(exact, 1.0);
  }
  EXPECT_EQ(importance_step(0.5, -1.0, 0.0, 1e3), 0.0);
  EXPECT_EQ(importance_step(0.5, 1.0, 1.0, 1e3), 1.0);
}

}  // namespace
}  // namespace stealthcov::core
