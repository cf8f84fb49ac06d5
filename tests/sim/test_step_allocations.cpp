// STYLE.md: no allocation per step. This binary replaces the global operator new and counts the
// calls between two points: over warm steps of the whole simulation step (command gate, coverage
// pass, controller, QP, integration and restoration) the count must be zero.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <new>
#include <numbers>
#include <string>

#include "stealthcov/core/geometry.hpp"
#include "stealthcov/sim/simulation.hpp"

// Eigen allocates with malloc, not operator new, so malloc and its relatives are replaced too
// (glibc lets a program interpose them and keeps its own under the __libc_ names).
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* p, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* p);
}

namespace {

std::atomic<long> news{0};     // calls of the global operator new
std::atomic<long> mallocs{0};  // calls of malloc and its relatives, operator new's among them

void count_malloc() { mallocs.fetch_add(1, std::memory_order_relaxed); }

void* counted_new(std::size_t size, std::size_t alignment = 0) {
  news.fetch_add(1, std::memory_order_relaxed);
  if (size == 0) size = 1;
  if (void* p = alignment > 0 ? aligned_alloc(alignment, (size + alignment - 1) / alignment * alignment)
                              : malloc(size)) {
    return p;
  }
  throw std::bad_alloc();
}

}  // namespace

extern "C" {
void* malloc(std::size_t size) {
  count_malloc();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  count_malloc();
  return __libc_calloc(count, size);
}
void* realloc(void* p, std::size_t size) {
  count_malloc();
  return __libc_realloc(p, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  count_malloc();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) {
  count_malloc();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  count_malloc();
  *out = __libc_memalign(alignment, size);
  return *out != nullptr || size == 0 ? 0 : ENOMEM;
}
void free(void* p) { __libc_free(p); }
}

void* operator new(std::size_t size) { return counted_new(size); }
void* operator new[](std::size_t size) { return counted_new(size); }
void* operator new(std::size_t size, std::align_val_t alignment) {
  return counted_new(size, static_cast<std::size_t>(alignment));
}
void* operator new[](std::size_t size, std::align_val_t alignment) {
  return counted_new(size, static_cast<std::size_t>(alignment));
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  news.fetch_add(1, std::memory_order_relaxed);
  return malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  news.fetch_add(1, std::memory_order_relaxed);
  return malloc(size == 0 ? 1 : size);
}
void operator delete(void* p) noexcept { free(p); }
void operator delete[](void* p) noexcept { free(p); }
void operator delete(void* p, std::size_t) noexcept { free(p); }
void operator delete[](void* p, std::size_t) noexcept { free(p); }
void operator delete(void* p, std::align_val_t) noexcept { free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { free(p); }

namespace stealthcov::sim {
namespace {

constexpr double kHalfPi = std::numbers::pi / 2.0;

// n drones on a circle around (0, 0, 2.2) on a coarse grid, pitch just above the gimbal floor
// for every other drone so that a downward pitch command cannot be followed in full.
SimulationConfig swarm_config(int n, core::StealthMode mode, bool float_lanes) {
  SimulationConfig config;
  config.grid.cell_size = 0.8;
  config.grid.num_yaw_bins = 5;
  config.grid.num_pitch_bins = 2;
  config.coverage.evaluation.threads = 1;
  config.coverage.evaluation.float_lanes = float_lanes;
  config.mode = mode;
  const double radius = n > 3 ? 3.0 : 1.0;
  for (int i = 0; i < n; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / n;
    const double pitch = i % 2 ? 0.12 : 1.2;
    config.initial_poses.push_back((Vector5() << radius * std::cos(angle), radius * std::sin(angle),
                                    2.05 + 0.3 * (i % 2), core::wrap_angle(angle), pitch)
                                       .finished());
  }
  return config;
}

struct Allocations {
  long news = 0, mallocs = 0;
};
Allocations allocations() { return {news.load(), mallocs.load()}; }
Allocations operator-(const Allocations& a, const Allocations& b) {
  return {a.news - b.news, a.mallocs - b.mallocs};
}

// Heap allocations over `counted` steps after `warm` steps.
Allocations allocations_over_steps(Simulation& simulation, int warm, int counted) {
  for (int k = 0; k < warm; ++k) simulation.step();
  const Allocations before = allocations();
  for (int k = 0; k < counted; ++k) simulation.step();
  return allocations() - before;
}

void expect_none(const Allocations& counted, const char* what) {
  EXPECT_EQ(counted.news, 0) << what << ": operator new calls";
  EXPECT_EQ(counted.mallocs, 0) << what << ": malloc calls (Eigen's among them)";
}

struct AllocationCase {
  int drones;
  core::StealthMode mode;
  bool float_lanes = false;  // EvaluationParams::float_lanes
};

class StepAllocations : public ::testing::TestWithParam<AllocationCase> {};

TEST_P(StepAllocations, WarmStepsAllocateNothing) {
  const AllocationCase c = GetParam();
  // The count is not vacuous: a step's first run sizes every buffer.
  {
    Simulation simulation(swarm_config(c.drones, c.mode, c.float_lanes), std::make_unique<ZeroInput>());
    const Allocations before = allocations();
    simulation.step();
    const Allocations first = allocations() - before;
    EXPECT_GT(first.mallocs, 0) << "the counter sees the first step's set-up";
  }
  // A circle with yaw and pitch rates: the command followed as given.
  {
    Simulation simulation(swarm_config(c.drones, c.mode, c.float_lanes),
                          std::make_unique<CircleInput>(0.5, Vector2(0.02, 0.01)));
    expect_none(allocations_over_steps(simulation, 3, 40), "circle");
  }
  // Down and pitching down, beyond the limits: saturated, clipped at the z floor and the gimbal
  // floor, the applied command chosen by the QP.
  {
    Simulation simulation(swarm_config(c.drones, c.mode, c.float_lanes),
                          std::make_unique<ConstantInput>((Vector5() << 0.9, 0.0, -0.5, 0.3, -0.2).finished()));
    long clipped = 0;
    expect_none(allocations_over_steps(simulation, 3, 40), "beyond the limits");
    for (int k = 0; k < 5; ++k) clipped += simulation.step().decision.human_clipped;
    EXPECT_GT(clipped, 0) << "the case reaches the stage where the QP chooses the command";
  }
}

INSTANTIATE_TEST_SUITE_P(SwarmSizesAndModes, StepAllocations,
                         ::testing::Values(AllocationCase{3, core::StealthMode::Off},
                                           AllocationCase{3, core::StealthMode::Paper},
                                           AllocationCase{3, core::StealthMode::Exact},
                                           AllocationCase{32, core::StealthMode::Off},
                                           AllocationCase{32, core::StealthMode::Paper},
                                           AllocationCase{32, core::StealthMode::Exact},
                                           AllocationCase{3, core::StealthMode::Exact, true},
                                           AllocationCase{32, core::StealthMode::Exact, true}),
                         [](const auto& info) {
                           const char* mode = info.param.mode == core::StealthMode::Off     ? "off"
                                              : info.param.mode == core::StealthMode::Paper ? "paper"
                                                                                            : "exact";
                           return std::to_string(info.param.drones) + "_drones_" + mode +
                                  (info.param.float_lanes ? "_float_lanes" : "");
                         });

}  // namespace
}  // namespace stealthcov::sim
