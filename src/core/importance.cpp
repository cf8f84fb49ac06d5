#include "stealthcov/core/importance.hpp"

namespace stealthcov::core {

double ImportanceField::mean() const {
  double sum = 0.0;
  for (float value : values) sum += value;
  return values.empty() ? 0.0 : sum / static_cast<double>(values.size());
}

}  // namespace stealthcov::core
