#include "stealthcov/core/coverage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include <xmmintrin.h>

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "stealthcov/core/fast_exp.hpp"
#include "stealthcov/core/geometry.hpp"

namespace stealthcov::core {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kTileEdge = 4;  // positions per tile along x and y (all of z)
constexpr int kLanes = 8;     // direction arrays are padded to a multiple of this

int padded(int nd) { return (nd + kLanes - 1) / kLanes * kLanes; }

// Per-drone sums over the cells a drone owns.
struct DroneSums {
  double cells = 0.0;
  double phi = 0.0;
  double phi_rate = 0.0;
  double k2_phi_rate = 0.0;
  Vector5 weighted_gradient = Vector5::Zero();  // Σ_{j∈V_i} w_j ∇f1(g_i, h_j)
};

// Everything one step shares between threads, read-only during the pass.
struct StepInputs {
  const CellGrid* grid;
  Index num_drones;
  std::vector<Vector3> positions, axes;
  std::vector<Matrix32> axis_jacobians;
  bool has_virtual;
  Vector3 virtual_position, virtual_axis;
  double inv_two_s1, inv_two_s2, inv_two_s3, inv_two_sb1, inv_two_sb2, inv_s2;
  double direction_span;  // max of the direction part of f1's exponent: (1 − c2)² ≤ 4
  double log_epsilon;     // −inf without culling
  double distance, delta, advance_dt;
  bool best_observer;
  const double* dx;
  const double* dy;
  const double* dz;
  bool float_lanes;
  const float* dx_float;  // the same directions rounded to float, for cell_pass's float lanes
  const float* dy_float;
  const float* dz_float;
};

// A drone seen from one position cell.
struct ViewerAtPosition {
  Index drone;
  Vector3 r_hat;
  double dist, c1, rho, exponent;  // position part P of −log f1
  int owned = 0;                   // bins it owns at this position
};

// Per-thread buffers, allocated once.
struct Scratch {
  std::vector<Index> tile_candidates;
  std::vector<ViewerAtPosition> viewers;
  std::vector<double> drone_lower_bound;
  std::vector<double> best_exponent, best_gap, worst_exponent, old_phi, rate, k2_rate, weighted_f1;
  std::vector<int> owner;
  int unseen_owned = 0;  // bins of a position no drone can view (‖r‖ < 1e−9 for all): drone 0's

  void resize(Index n, int nd) {
    const auto directions = static_cast<std::size_t>(padded(nd));
    for (auto* buffer : {&best_exponent, &best_gap, &worst_exponent, &old_phi, &rate, &k2_rate, &weighted_f1}) {
      buffer->resize(directions);
    }
    owner.resize(directions);
    drone_lower_bound.resize(static_cast<std::size_t>(n));
    tile_candidates.reserve(static_cast<std::size_t>(n));
    viewers.reserve(static_cast<std::size_t>(n));
  }
};

// float32 products of small terms (k⁴ at |k| ~ 1e−10, x² in the decay polynomial) are subnormal
// in many cells, and every subnormal result costs a microcode assist on x86. Within the pass they
// are flushed to zero (MXCSR FTZ and DAZ), an absolute change below 1.2e−38 per term; the
// thread's previous mode is restored when the guard leaves scope.
class FlushSubnormals {
 public:
  FlushSubnormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | kFlushToZero | kDenormalsAreZero); }
  ~FlushSubnormals() { _mm_setcsr(saved_); }
  FlushSubnormals(const FlushSubnormals&) = delete;
  FlushSubnormals& operator=(const FlushSubnormals&) = delete;

 private:
  static constexpr unsigned kFlushToZero = 0x8000, kDenormalsAreZero = 0x0040;
  unsigned saved_;
};

// Lower and upper bounds of the position part P of −log f1 for every position of a tile.
void tile_exponent_bounds(const StepInputs& in, const Vector3& box_lo, const Vector3& box_hi,
                          Index i, double& lower, double& upper) {
  const Vector3& p = in.positions[static_cast<std::size_t>(i)];
  const Vector3 nearest = p.cwiseMax(box_lo).cwiseMin(box_hi);
  const Vector3 farthest((p.x() - box_lo.x() > box_hi.x() - p.x()) ? box_lo.x() : box_hi.x(),
                         (p.y() - box_lo.y() > box_hi.y() - p.y()) ? box_lo.y() : box_hi.y(),
                         (p.z() - box_lo.z() > box_hi.z() - p.z()) ? box_lo.z() : box_hi.z());
  const double rho_lo = (nearest - p).norm() - in.distance;
  const double rho_hi = (farthest - p).norm() - in.distance;
  const double rho_min = (rho_lo <= 0.0 && rho_hi >= 0.0) ? 0.0 : std::min(std::abs(rho_lo), std::abs(rho_hi));
  const double rho_max = std::max(std::abs(rho_lo), std::abs(rho_hi));
  lower = rho_min * rho_min * in.inv_two_s3;
  upper = rho_max * rho_max * in.inv_two_s3 + 4.0 * in.inv_two_s1;  // (1 − c1)² ≤ 4
}

// clang 14 (the fuzzers' compiler) cannot clone templates: there the one default version.
#if defined(__clang__)
#define STEALTHCOV_CLONES
#else
#define STEALTHCOV_CLONES [[gnu::target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")]]
#endif

// kLanes doubles (or 64-bit masks, or 32-bit ints and floats) as one value: the accumulators of a
// sum over bins stay in registers (a zmm each under AVX-512) where arrays of lanes were spilled to
// the stack, and each lane adds its bins in the same order as a scalar loop over that lane would.
using Lanes = double __attribute__((vector_size(kLanes * sizeof(double))));
using LaneMask = std::int64_t __attribute__((vector_size(kLanes * sizeof(std::int64_t))));
using IntLanes = std::int32_t __attribute__((vector_size(kLanes * sizeof(std::int32_t))));
using FloatLanes = float __attribute__((vector_size(kLanes * sizeof(float))));

// Vectors pass by reference here: by value they would change the ABI between the clones.
template <class Vector, class Element>
[[gnu::always_inline]] inline void load_lanes(Vector& v, const Element* p) {
  std::memcpy(&v, p, sizeof v);
}

// Every viewer's exponents −P − Q(b) folded into the argmax over the viewers (ties to the lowest
// index, as viewers come in drone order), with the owner's gap 1 − c2 and, for the paper's literal
// rule, the minimum: one sweep over the bins, 8 at a time, the running values in registers. The
// owner is carried as a double so that every select is one of doubles on a comparison of doubles
// written inside it (GCC 12 splits selects of integer lanes, or on a comparison kept as a value,
// into scalar code). At least one viewer; bins up to the next multiple of 8 are written.
template <bool kTrackWorst>
STEALTHCOV_CLONES
void fold_viewers(const double* __restrict dx, const double* __restrict dy, const double* __restrict dz,
                  int nd, const ViewerAtPosition* viewers, int count, double inv_two_s2,
                  double* __restrict best, int* __restrict owner, double* __restrict gap_of_best,
                  double* __restrict worst) {
  const Lanes zero{};
  // 1 − c2 of one viewer in 8 directions (through a reference: see load_lanes).
  const auto gap_of = [](const ViewerAtPosition& v, const Lanes& x, const Lanes& y, const Lanes& z, Lanes& gap) {
    gap = 1.0 + x * v.r_hat.x() + y * v.r_hat.y() + z * v.r_hat.z();
  };
  for (int b0 = 0; b0 < nd; b0 += kLanes) {
    Lanes x, y, z;
    load_lanes(x, dx + b0);
    load_lanes(y, dy + b0);
    load_lanes(z, dz + b0);
    Lanes gap, g;
    gap_of(viewers[0], x, y, z, gap);
    Lanes top = -viewers[0].exponent - gap * gap * inv_two_s2;
    Lanes least = top;
    Lanes top_drone = zero + static_cast<double>(viewers[0].drone);
    for (int v = 1; v < count; ++v) {
      gap_of(viewers[v], x, y, z, g);
      const Lanes e = -viewers[v].exponent - g * g * inv_two_s2;
      top_drone = e > top ? zero + static_cast<double>(viewers[v].drone) : top_drone;
      gap = e > top ? g : gap;
      top = e > top ? e : top;
      if constexpr (kTrackWorst) least = e < least ? e : least;
    }
    std::memcpy(best + b0, &top, sizeof top);
    std::memcpy(gap_of_best + b0, &gap, sizeof gap);
    if constexpr (kTrackWorst) std::memcpy(worst + b0, &least, sizeof least);
    const IntLanes owners = __builtin_convertvector(top_drone, IntLanes);
    std::memcpy(owner + b0, &owners, sizeof owners);
  }
}

// How many bins one drone owns.
STEALTHCOV_CLONES
int owned_bins(const int* __restrict owner, int padded_nd, int drone) {
  int count = 0;
  for (int b = 0; b < padded_nd; ++b) count += owner[b] == drone ? 1 : 0;
  return count;
}

// The owner of every direction bin of a position: the argmax of the exponent of f1 over the
// competing drones, ties to the lowest index (errata E5), or drone 0 where none can view the
// position at all; padding owns nothing. Counts the bins each drone owns, and the bins folded.
void find_owners(const StepInputs& in, Scratch& s, int nd, EvaluationStatistics& counts) {
  double* best = s.best_exponent.data();
  double* gap_of_best = s.best_gap.data();
  double* worst = s.worst_exponent.data();
  int* owner = s.owner.data();
  const int padded_nd = padded(nd);
  const auto count = static_cast<int>(s.viewers.size());
  if (count == 0) {
    for (int b = 0; b < padded_nd; ++b) {
      best[b] = -kInf;
      worst[b] = kInf;
      owner[b] = 0;
      gap_of_best[b] = 0.0;
    }
  } else {
    const auto fold = in.best_observer ? fold_viewers<false> : fold_viewers<true>;
    fold(in.dx, in.dy, in.dz, nd, s.viewers.data(), count, in.inv_two_s2, best, owner, gap_of_best, worst);
    counts.bins_folded += static_cast<std::int64_t>(count) * padded_nd;
  }
  for (int b = nd; b < padded_nd; ++b) gap_of_best[b] = 0.0;
  for (int b = nd; b < padded_nd; ++b) owner[b] = -1;
  s.unseen_owned = count == 0 ? nd : 0;
  for (ViewerAtPosition& v : s.viewers) v.owned = owned_bins(owner, padded_nd, static_cast<int>(v.drone));
}

// Lane l is the owner test of bin b0 + l.
[[gnu::always_inline]] inline void owned_lanes(LaneMask& mine, const int* owner, int b0, int drone) {
  IntLanes owners;
  load_lanes(owners, owner + b0);
  mine = __builtin_convertvector(owners == drone, LaneMask);
}

// Σ over lanes in lane order.
[[gnu::always_inline]] inline double lane_sum(const Lanes& v) {
  double sum = 0.0;
  for (int l = 0; l < kLanes; ++l) sum += v[l];
  return sum;
}

// Bins and Σφ of the bins one drone owns (positions where only the partition matters).
STEALTHCOV_CLONES
void owner_cells(const int* __restrict owner, const float* __restrict phi, int nd, int drone,
                 double& cells, double& phi_sum) {
  const Lanes zero{}, one = zero + 1.0;
  Lanes lanes_cells{}, lanes_phi{};
  const int full = nd / kLanes * kLanes;
  for (int b0 = 0; b0 < full; b0 += kLanes) {
    LaneMask mine;
    owned_lanes(mine, owner, b0, drone);
    FloatLanes phi_lanes;
    load_lanes(phi_lanes, phi + b0);
    lanes_cells += mine ? one : zero;
    lanes_phi += mine ? __builtin_convertvector(phi_lanes, Lanes) : zero;
  }
  cells = lane_sum(lanes_cells);
  phi_sum = lane_sum(lanes_phi);
  for (int b = full; b < nd; ++b) {
    if (owner[b] == drone) {
      cells += 1.0;
      phi_sum += phi[b];
    }
  }
}

// The per-direction work of an active position: f2, f1 of the owner, k, φ̇, the weights of β,
// and the φ update, in Real = double (8 lanes under AVX-512) or float (16 lanes,
// EvaluationParams::float_lanes); every sum over cells is then taken in double (owner_sums), and
// ownership is decided before, on double exponents. Branch-free so that it vectorises: every exp
// is evaluated, then selected.
//
// The float version's error against the double one, u = 2^−24 ≈ 6e−8 (float's unit roundoff):
// - f1: its exponent (double, from fold_drone) rounded to float and fast_exp(float) give
//   f1 (1 + ξ), |ξ| ≤ |e| u + 2u; as |e| e^e ≤ 1/e, |Δf1| ≤ 2.4u.
// - f2: the gap g = 1 + d·r̂ is formed in float from rounded d and r̂ (≈ 3u absolute), which moves
//   f2 by f2 |Δg| g/σ̄2² ≤ 3u e^−½/σ̄2 ≈ 15u at σ̄2 = 0.12; with fast_exp, |Δf2| ≤ 18u.
// - so |Δk| ≤ 20u ≈ 1.2e−6 absolute; culling decides alike except within rounding of ε, where
//   |k| < ε either way. With |k|, φ, (k+1)/2 ≤ 1 and a few roundings per term (4u):
//   φ̇ = δk²((k+1)/2 − φ):   |Δφ̇| ≤ δ(2|k| + k²/2)|Δk| + 4u|φ̇|
//   w f1, w = 1.5k² + k − 2kφ: |Δ(w f1)| ≤ (3|k| + 1 + 2φ)|Δk| f1 + |w| |Δf1| + 4u|w f1|
//   φ⁺ = φ + ((k+1)/2 − φ)(1 − exp(−δk²dt)), whose correction is at most δdt:
//                             |Δφ⁺| ≤ u φ⁺ + δdt(|Δk|/2 + 4u)
//   where the double version's φ⁺ is rounded to float as well (u φ⁺).
// φ's float storage already carries u φ per cell, of the order of the new rounding of (k+1)/2 − φ.
// J reads φ as stored and does not change. b, c and β are these terms summed over a drone's cells
// and divided by m: relative to them the bounds are ≲ 2|Δk|/|k| over the cells that matter, and
// errors of both signs cancel in the sums; Coverage.FloatLanesAgreeWithTheReference measures
// 4.7e−7 relative at worst on b, c and β (tolerance 1e−4) and φ within 1e−6 after 10 steps.
template <class Real, bool kBestObserver, bool kSmallDecay>
STEALTHCOV_CLONES
void cell_pass(const Real* __restrict dx, const Real* __restrict dy, const Real* __restrict dz,
               int nd, Real vx, Real vy, Real vz, Real virtual_exponent, Real inv_two_sb2,
               const double* __restrict best, const double* __restrict worst, Real log_epsilon,
               Real delta, Real dt, float* __restrict phi, double* __restrict old_phi,
               double* __restrict rate, double* __restrict k2_rate, double* __restrict weighted_f1) {
  constexpr Real kZero = 0, kHalf = 0.5, kOne = 1, kTwo = 2, kOneAndHalf = 1.5;
  const bool advance = dt > kZero;
#pragma GCC unroll 2
  for (int b = 0; b < nd; ++b) {
    const Real virtual_gap = kOne + dx[b] * vx + dy[b] * vy + dz[b] * vz;
    const Real e2 = -virtual_exponent - virtual_gap * virtual_gap * inv_two_sb2;
    const Real f2 = fast_exp(e2);
    const Real e_best = static_cast<Real>(best[b]);
    const Real f1_best = fast_exp(e_best);
    Real e_observer = e_best, f1_observer = f1_best;
    if constexpr (!kBestObserver) {
      e_observer = static_cast<Real>(worst[b]);
      f1_observer = fast_exp(e_observer);
    }
    const bool culled = std::max(e_observer, e2) < log_epsilon;
    const Real k = culled ? kZero : f2 - f1_observer;
    const Real phi_value = phi[b];
    old_phi[b] = phi_value;
    const Real r = importance_rate(delta, k, phi_value);
    rate[b] = r;
    k2_rate[b] = k * k * r;
    weighted_f1[b] = (kOneAndHalf * k * k + k - kTwo * k * phi_value) * f1_best;
    const Real target = kHalf * (k + kOne);
    const Real x = -delta * k * k * dt;
    // 1 − exp(x) for x ∈ [−δ dt, 0]: a degree-6 Taylor polynomial where δ dt ≤ 0.05 (relative
    // error below 0.05⁶/5040 ≈ 3e−12), 1 − the general exp otherwise.
    const Real growth = kSmallDecay
        ? -x * (kOne + x * (Real(1.0 / 2.0) + x * (Real(1.0 / 6.0) + x * (Real(1.0 / 24.0) +
                x * (Real(1.0 / 120.0) + x * Real(1.0 / 720.0))))))
        : kOne - fast_exp(x);
    // φ + (φ* − φ)(1 − e^x) rather than φ* + (φ − φ*) e^x: the correction is small, so float
    // rounds φ⁺ about as finely as φ itself.
    const Real next = phi_value + (target - phi_value) * growth;
    phi[b] = advance ? static_cast<float>(next) : phi[b];
  }
}

// Sums over the direction bins one drone owns, one accumulator per lane. terms: φ, φ̇, k²φ̇, S0 = Σ w f1, S1 = Σ w f1 (1−c2)/σ2² d.
enum { kPhi, kRate, kK2Rate, kS0, kS1x, kS1y, kS1z, kTerms };

STEALTHCOV_CLONES
void owner_sums(const double* __restrict dx, const double* __restrict dy, const double* __restrict dz,
                int padded_nd, int drone, const int* __restrict owner,
                const double* __restrict gap, const double* __restrict old_phi,
                const double* __restrict rate, const double* __restrict k2_rate,
                const double* __restrict weighted_f1, double inv_s2, double* __restrict total) {
  const Lanes zero{};
  Lanes phi{}, rate_sum{}, k2_rate_sum{}, s0{}, s1x{}, s1y{}, s1z{};
  for (int b0 = 0; b0 < padded_nd; b0 += kLanes) {
    LaneMask mine;
    owned_lanes(mine, owner, b0, drone);
    Lanes phi_b, rate_b, k2_rate_b, weighted_f1_b, gap_b, dx_b, dy_b, dz_b;
    load_lanes(phi_b, old_phi + b0);
    load_lanes(rate_b, rate + b0);
    load_lanes(k2_rate_b, k2_rate + b0);
    load_lanes(weighted_f1_b, weighted_f1 + b0);
    load_lanes(gap_b, gap + b0);
    load_lanes(dx_b, dx + b0);
    load_lanes(dy_b, dy + b0);
    load_lanes(dz_b, dz + b0);
    phi += mine ? phi_b : zero;
    rate_sum += mine ? rate_b : zero;
    k2_rate_sum += mine ? k2_rate_b : zero;
    const Lanes w = mine ? weighted_f1_b : zero;
    s0 += w;
    const Lanes moment = w * gap_b * inv_s2;
    s1x += moment * dx_b;
    s1y += moment * dy_b;
    s1z += moment * dz_b;
  }
  total[kPhi] = lane_sum(phi);
  total[kRate] = lane_sum(rate_sum);
  total[kK2Rate] = lane_sum(k2_rate_sum);
  total[kS0] = lane_sum(s0);
  total[kS1x] = lane_sum(s1x);
  total[kS1y] = lane_sum(s1y);
  total[kS1z] = lane_sum(s1z);
}

// One tile of positions: all of its per-direction work and its per-drone sums.
void process_tile(const StepInputs& in, int tile_x, int tile_y, float* phi_values, Scratch& s,
                  DroneSums* tile_sums, EvaluationStatistics& counts) {
  const CellGrid& grid = *in.grid;
  const int nd = grid.num_directions();
  const int padded_nd = padded(nd);
  const int x_begin = tile_x * kTileEdge, x_end = std::min(grid.nx(), x_begin + kTileEdge);
  const int y_begin = tile_y * kTileEdge, y_end = std::min(grid.ny(), y_begin + kTileEdge);
  const Vector3 box_lo = grid.position_center(x_begin, y_begin, 0);
  const Vector3 box_hi = grid.position_center(x_end - 1, y_end - 1, grid.nz() - 1);
  const Index n = in.num_drones;
  const bool culling = in.log_epsilon > -kInf;

  // Drones that can own a cell of this tile, and whether any can see one above ε.
  s.tile_candidates.clear();
  bool tile_drone_active = false;
  if (in.best_observer) {
    double best_upper = kInf;
    std::vector<double>& lower = s.drone_lower_bound;
    for (Index i = 0; i < n; ++i) {
      double lo = 0.0, hi = 0.0;
      tile_exponent_bounds(in, box_lo, box_hi, i, lo, hi);
      lower[static_cast<std::size_t>(i)] = lo;
      best_upper = std::min(best_upper, hi);
    }
    for (Index i = 0; i < n; ++i) {
      const double lo = lower[static_cast<std::size_t>(i)];
      if (lo <= best_upper + in.direction_span) {
        s.tile_candidates.push_back(i);
        tile_drone_active = tile_drone_active || -lo >= in.log_epsilon;
      }
    }
  } else {
    for (Index i = 0; i < n; ++i) s.tile_candidates.push_back(i);
    tile_drone_active = true;
  }

  for (Index i = 0; i < n; ++i) tile_sums[i] = DroneSums{};
  for (int ix = x_begin; ix < x_end; ++ix) {
    for (int iy = y_begin; iy < y_end; ++iy) {
      for (int iz = 0; iz < grid.nz(); ++iz) {
        const std::int64_t position = grid.position_index(ix, iy, iz);
        const Vector3 q = grid.position_center(ix, iy, iz);
        float* phi = phi_values + position * nd;
        ++counts.positions;

        // Position terms of every candidate drone; keep those that can own a cell here.
        s.viewers.clear();
        double best_position_exponent = kInf;
        const auto add_viewer = [&](Index i) {
          const Vector3 r = q - in.positions[static_cast<std::size_t>(i)];
          const double dist = r.norm();
          if (dist < kMinViewDistance) {
            // f1 = 0 in every direction: it never owns, but it is the worst observer.
            if (!in.best_observer) s.viewers.push_back({i, Vector3::Zero(), dist, 0.0, 0.0, kInf});
            return;
          }
          ViewerAtPosition v{i, r / dist, dist, 0.0, dist - in.distance, 0.0};
          v.c1 = in.axes[static_cast<std::size_t>(i)].dot(v.r_hat);
          const double axis_gap = 1.0 - v.c1;
          v.exponent = axis_gap * axis_gap * in.inv_two_s1 + v.rho * v.rho * in.inv_two_s3;
          best_position_exponent = std::min(best_position_exponent, v.exponent);
          s.viewers.push_back(v);
        };
        for (Index i : s.tile_candidates) add_viewer(i);
        // The tile's bounds assume a finite exponent; a candidate sitting on this very centre has
        // none, and the owner is then the best of all the others.
        if (s.viewers.empty() && in.best_observer) {
          for (Index i = 0; i < n; ++i) add_viewer(i);
        }
        if (in.best_observer) {
          std::erase_if(s.viewers, [&](const ViewerAtPosition& v) {
            return v.exponent > best_position_exponent + in.direction_span;
          });
        }

        bool virtual_active = false;
        Vector3 virtual_r_hat = Vector3::Zero();
        double virtual_exponent = kInf;
        if (in.has_virtual) {
          const Vector3 r = q - in.virtual_position;
          const double dist = r.norm();
          if (dist >= kMinViewDistance) {
            virtual_r_hat = r / dist;
            const double axis_gap = 1.0 - in.virtual_axis.dot(virtual_r_hat);
            virtual_exponent = axis_gap * axis_gap * in.inv_two_sb1;
            virtual_active = -virtual_exponent >= in.log_epsilon;
          }
        }
        bool drone_active = !culling;
        if (culling && tile_drone_active) {
          for (const ViewerAtPosition& v : s.viewers) drone_active = drone_active || -v.exponent >= in.log_epsilon;
        }
        const bool active = !in.best_observer || virtual_active || drone_active;

        if (!active) {
          // |k| < ε in every direction: only |V_i| and J_i need the owners.
          double phi_sum = 0.0;
          const bool single_owner = s.viewers.size() == 1;
          if (s.viewers.empty() || single_owner) {
            for (int b = 0; b < nd; ++b) phi_sum += phi[b];
            DroneSums& owner_sums = tile_sums[s.viewers.empty() ? 0 : s.viewers[0].drone];
            owner_sums.cells += nd;
            owner_sums.phi += phi_sum;
            continue;
          }
          ++counts.positions_partition_only;
          find_owners(in, s, nd, counts);
          const auto add_owner = [&](Index drone) {
            double cells = 0.0, phi_sum = 0.0;
            owner_cells(s.owner.data(), phi, nd, static_cast<int>(drone), cells, phi_sum);
            counts.bins_counted += nd;
            tile_sums[drone].cells += cells;
            tile_sums[drone].phi += phi_sum;
          };
          for (const ViewerAtPosition& v : s.viewers) {
            if (v.owned > 0) add_owner(v.drone);
          }
          if (s.unseen_owned > 0) add_owner(0);
          continue;
        }

        ++counts.positions_active;
        find_owners(in, s, nd, counts);
        double* old_phi = s.old_phi.data();
        double* rate = s.rate.data();
        double* k2_rate = s.k2_rate.data();
        double* weighted_f1 = s.weighted_f1.data();
        const bool small_decay = in.delta * in.advance_dt <= 0.05;
        const auto run_pass = [&]<class Real>(const Real* dx, const Real* dy, const Real* dz) {
          const auto pass = in.best_observer
              ? (small_decay ? cell_pass<Real, true, true> : cell_pass<Real, true, false>)
              : (small_decay ? cell_pass<Real, false, true> : cell_pass<Real, false, false>);
          const auto lane = [](double value) { return static_cast<Real>(value); };
          pass(dx, dy, dz, nd, lane(virtual_r_hat.x()), lane(virtual_r_hat.y()), lane(virtual_r_hat.z()),
               lane(virtual_exponent), lane(in.inv_two_sb2), s.best_exponent.data(), s.worst_exponent.data(),
               lane(in.log_epsilon), lane(in.delta), lane(in.advance_dt), phi, old_phi, rate, k2_rate,
               weighted_f1);
        };
        if (in.float_lanes) {
          run_pass(in.dx_float, in.dy_float, in.dz_float);
        } else {
          run_pass(in.dx, in.dy, in.dz);
        }
        for (int b = nd; b < padded_nd; ++b) old_phi[b] = rate[b] = k2_rate[b] = weighted_f1[b] = 0.0;
        // Sums per owner: the drones competing here, and drone 0 where no drone can view.
        const auto accumulate_owner = [&](Index drone, int owned, const ViewerAtPosition* view) {
          double total[kTerms];
          owner_sums(in.dx, in.dy, in.dz, padded_nd, static_cast<int>(drone), s.owner.data(),
                     s.best_gap.data(), old_phi, rate, k2_rate, weighted_f1, in.inv_s2, total);
          counts.bins_summed += padded_nd;
          const double phi_sum = total[kPhi], rate_sum = total[kRate];
          const double k2_rate_sum = total[kK2Rate], s0 = total[kS0];
          const double s1x = total[kS1x], s1y = total[kS1y], s1z = total[kS1z];
          DroneSums& sums = tile_sums[drone];
          sums.cells += owned;
          sums.phi += phi_sum;
          sums.phi_rate += rate_sum;
          sums.k2_phi_rate += k2_rate_sum;
          if (view == nullptr || (s0 == 0.0 && s1x == 0.0 && s1y == 0.0 && s1z == 0.0)) return;
          // Σ_b w f1 ∇f1 = S0·[(1−c1)/σ1² ∂c1/∂p − ρ/σ3² ∂ρ/∂p] + Π S1/‖r‖, and S0 (1−c1)/σ1² ∂c1/∂θ.
          const Vector3& r_hat = view->r_hat;
          const Vector3& axis = in.axes[static_cast<std::size_t>(drone)];
          const Vector3 moment(s1x, s1y, s1z);
          const Vector3 projected_axis = axis - r_hat * r_hat.dot(axis);
          const Vector3 projected_moment = moment - r_hat * r_hat.dot(moment);
          const double axis_weight = (1.0 - view->c1) * 2.0 * in.inv_two_s1;
          const double distance_weight = view->rho * 2.0 * in.inv_two_s3;
          sums.weighted_gradient.head<3>() +=
              s0 * (-axis_weight / view->dist * projected_axis + distance_weight * r_hat) +
              projected_moment / view->dist;
          const Eigen::RowVector2d dc1_dtheta =
              r_hat.transpose() * in.axis_jacobians[static_cast<std::size_t>(drone)];
          sums.weighted_gradient.tail<2>() += s0 * axis_weight * dc1_dtheta.transpose();
        };
        for (const ViewerAtPosition& v : s.viewers) {
          if (v.owned > 0) accumulate_owner(v.drone, v.owned, &v);
        }
        if (s.unseen_owned > 0) accumulate_owner(0, s.unseen_owned, nullptr);
      }
    }
  }
}

}  // namespace

struct CoverageEvaluator::Impl {
  const CellGrid& grid;
  CoverageParams params;
  std::vector<double> dx, dy, dz;
  std::vector<float> dx_float, dy_float, dz_float;
  std::unique_ptr<tbb::task_arena> arena;
  tbb::enumerable_thread_specific<Scratch> scratch;
  std::vector<DroneSums> tile_sums;  // tiles × drones
  std::vector<DroneSums> sums;       // per drone
  std::vector<EvaluationStatistics> tile_counts;
  StepInputs inputs{};
  EvaluationStatistics statistics;
  int tiles_x, tiles_y;

  Impl(const CellGrid& g, const CoverageParams& p) : grid(g), params(p) {
    const int nd = grid.num_directions();
    for (int b = 0; b < nd; ++b) {
      dx.push_back(grid.direction(b).x());
      dy.push_back(grid.direction(b).y());
      dz.push_back(grid.direction(b).z());
    }
    for (auto* d : {&dx, &dy, &dz}) d->resize(static_cast<std::size_t>(padded(nd)), 0.0);
    dx_float.assign(dx.begin(), dx.end());
    dy_float.assign(dy.begin(), dy.end());
    dz_float.assign(dz.begin(), dz.end());
    const int threads = params.evaluation.threads > 0 ? params.evaluation.threads
                                                       : tbb::this_task_arena::max_concurrency();
    arena = std::make_unique<tbb::task_arena>(threads);
    tiles_x = (grid.nx() + kTileEdge - 1) / kTileEdge;
    tiles_y = (grid.ny() + kTileEdge - 1) / kTileEdge;
    tile_counts.resize(static_cast<std::size_t>(tiles_x) * static_cast<std::size_t>(tiles_y));
  }
};

CoverageEvaluator::CoverageEvaluator(const CellGrid& grid, const CoverageParams& params)
    : impl_(std::make_unique<Impl>(grid, params)) {}

CoverageEvaluator::~CoverageEvaluator() = default;

const CellGrid& CoverageEvaluator::grid() const { return impl_->grid; }
const CoverageParams& CoverageEvaluator::params() const { return impl_->params; }
const EvaluationStatistics& CoverageEvaluator::statistics() const { return impl_->statistics; }

void CoverageEvaluator::evaluate(const Swarm& swarm, const AveragePose& average,
                                 ImportanceField& phi, double advance_dt, CoverageEvaluation& out) {
  Impl& impl = *impl_;
  const CoverageParams& params = impl.params;
  const SensingParams& sensing = params.sensing;
  const Index n = swarm.size();
  const int nd = impl.grid.num_directions();

  StepInputs& in = impl.inputs;
  in.grid = &impl.grid;
  in.num_drones = n;
  in.positions.resize(static_cast<std::size_t>(n));
  in.axes.resize(static_cast<std::size_t>(n));
  in.axis_jacobians.resize(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    in.positions[static_cast<std::size_t>(i)] = swarm.position(i);
    in.axes[static_cast<std::size_t>(i)] = swarm.axis(i);
    in.axis_jacobians[static_cast<std::size_t>(i)] = optical_axis_jacobian(swarm.yaw(i), swarm.pitch(i));
  }
  in.has_virtual = !average.degenerate;
  in.virtual_position = average.position;
  in.virtual_axis = average.axis;
  in.inv_two_s1 = 1.0 / (2.0 * sensing.sigma_axis * sensing.sigma_axis);
  in.inv_two_s2 = 1.0 / (2.0 * sensing.sigma_direction * sensing.sigma_direction);
  in.inv_two_s3 = 1.0 / (2.0 * sensing.sigma_distance * sensing.sigma_distance);
  in.inv_two_sb1 = 1.0 / (2.0 * sensing.sigma_bar_axis * sensing.sigma_bar_axis);
  in.inv_two_sb2 = 1.0 / (2.0 * sensing.sigma_bar_direction * sensing.sigma_bar_direction);
  in.inv_s2 = 2.0 * in.inv_two_s2;
  in.direction_span = 4.0 * in.inv_two_s2;
  in.log_epsilon = params.evaluation.culling ? std::log(params.evaluation.cull_epsilon) : -kInf;
  in.distance = sensing.distance;
  in.delta = params.importance.delta;
  in.advance_dt = advance_dt;
  in.best_observer = params.importance.observer == ObserverRule::Best;
  in.dx = impl.dx.data();
  in.dy = impl.dy.data();
  in.dz = impl.dz.data();
  in.float_lanes = params.evaluation.float_lanes;
  in.dx_float = impl.dx_float.data();
  in.dy_float = impl.dy_float.data();
  in.dz_float = impl.dz_float.data();

  const std::size_t num_tiles = impl.tile_counts.size();
  impl.tile_sums.resize(num_tiles * static_cast<std::size_t>(n));
  float* phi_values = phi.values.data();
  impl.arena->execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, num_tiles), [&](const tbb::blocked_range<std::size_t>& range) {
      const FlushSubnormals flush;
      Scratch& scratch = impl.scratch.local();
      scratch.resize(n, nd);
      for (std::size_t tile = range.begin(); tile != range.end(); ++tile) {
        EvaluationStatistics& counts = impl.tile_counts[tile];
        counts = EvaluationStatistics{};
        process_tile(in, static_cast<int>(tile) / impl.tiles_y, static_cast<int>(tile) % impl.tiles_y,
                     phi_values, scratch, impl.tile_sums.data() + tile * static_cast<std::size_t>(n), counts);
      }
    });
  });

  // Tiles are added in index order, so the sums do not depend on the thread count.
  std::vector<DroneSums>& sums = impl.sums;
  sums.assign(static_cast<std::size_t>(n), DroneSums{});
  impl.statistics = EvaluationStatistics{};
  for (std::size_t tile = 0; tile < num_tiles; ++tile) {
    for (Index i = 0; i < n; ++i) {
      const DroneSums& t = impl.tile_sums[tile * static_cast<std::size_t>(n) + static_cast<std::size_t>(i)];
      DroneSums& total = sums[static_cast<std::size_t>(i)];
      total.cells += t.cells;
      total.phi += t.phi;
      total.phi_rate += t.phi_rate;
      total.k2_phi_rate += t.k2_phi_rate;
      total.weighted_gradient += t.weighted_gradient;
    }
    impl.statistics += impl.tile_counts[tile];
  }

  const double m = static_cast<double>(impl.grid.num_cells());
  const double delta = params.importance.delta;
  const PerformanceParams& performance = params.performance;
  out.drones.resize(static_cast<std::size_t>(n));
  out.cost = 0.0;
  out.cost_rate = 0.0;
  for (Index i = 0; i < n; ++i) {
    const DroneSums& s = sums[static_cast<std::size_t>(i)];
    DroneCoverage& drone = out.drones[static_cast<std::size_t>(i)];
    drone.cells = static_cast<std::int64_t>(s.cells);
    drone.cost = s.phi / m;
    drone.importance_decay = -s.phi_rate / m;
    drone.b = drone.importance_decay - s.cells * performance.gamma / m;
    drone.beta = (delta / m) * s.weighted_gradient;
    drone.c = -(delta / m) * s.k2_phi_rate - performance.alpha_gain * drone.b;
    out.cost += drone.cost;
    out.cost_rate += s.phi_rate / m;
  }
}

}  // namespace stealthcov::core
