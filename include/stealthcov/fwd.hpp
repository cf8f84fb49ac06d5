#pragma once
// Eigen types shared by every layer, so signatures stay short and no copy happens by accident.
#include <Eigen/Core>

namespace stealthcov {

using Index = Eigen::Index;
using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using Vector2 = Eigen::Vector2d;
using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
using Vector5 = Eigen::Matrix<double, 5, 1>;
using Matrix32 = Eigen::Matrix<double, 3, 2>;

using ConstRefVector = const Eigen::Ref<const Vector>&;
using ConstRefMatrix = const Eigen::Ref<const Matrix>&;
using RefVector = Eigen::Ref<Vector>;

}  // namespace stealthcov
