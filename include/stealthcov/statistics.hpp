#pragma once
// Order statistics of timing samples, shared by the run summary, the benchmark and the
// reconstruction session.
#include <algorithm>
#include <cmath>
#include <vector>

namespace stealthcov {

// The q-quantile (nearest rank) of the values; 0 for none.
inline double quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const auto rank = static_cast<std::ptrdiff_t>(std::lround(q * static_cast<double>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + rank, values.end());
  return values[static_cast<std::size_t>(rank)];
}

inline double median(std::vector<double> values) { return quantile(std::move(values), 0.5); }

}  // namespace stealthcov
