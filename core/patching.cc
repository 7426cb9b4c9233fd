#include "core/patching.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <string>

namespace pointmark {
namespace {

Eigen::Vector3d PrincipalAxis(const Eigen::MatrixX3d& points, const std::vector<int32_t>& idx) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int32_t i : idx) mean += points.row(i).transpose();
  mean /= static_cast<double>(idx.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int32_t i : idx) {
    const Eigen::Vector3d d = points.row(i).transpose() - mean;
    cov.noalias() += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
  Eigen::Vector3d axis = solver.eigenvectors().col(2);
  // The solver's sign is arbitrary, and it decides which half of an odd set
  // gets the median point: fix it, so the layout depends on the points alone.
  Eigen::Index largest = 0;
  axis.cwiseAbs().maxCoeff(&largest);  // first of equal magnitudes
  return axis[largest] < 0 ? Eigen::Vector3d(-axis) : axis;
}

void Split(const Eigen::MatrixX3d& points, std::vector<int32_t> idx, int target,
           std::vector<std::vector<int32_t>>* out) {
  if (idx.size() < 2 * static_cast<size_t>(target)) {
    std::sort(idx.begin(), idx.end());
    out->push_back(std::move(idx));
    return;
  }
  const Eigen::Vector3d axis = PrincipalAxis(points, idx);
  std::vector<std::pair<double, int32_t>> keyed(idx.size());
  for (size_t i = 0; i < idx.size(); ++i) keyed[i] = {points.row(idx[i]).dot(axis), idx[i]};
  const size_t half = keyed.size() / 2;
  std::nth_element(keyed.begin(), keyed.begin() + half, keyed.end());
  std::vector<int32_t> lower(half), upper(keyed.size() - half);
  for (size_t i = 0; i < half; ++i) lower[i] = keyed[i].second;
  for (size_t i = half; i < keyed.size(); ++i) upper[i - half] = keyed[i].second;
  idx.clear();
  idx.shrink_to_fit();
  Split(points, std::move(lower), target, out);
  Split(points, std::move(upper), target, out);
}

}  // namespace

Result<std::vector<std::vector<int32_t>>> BuildPatches(const Eigen::MatrixX3d& points, int target) {
  if (target < 1)
    return InvalidArgument("patch size must be positive, got " + std::to_string(target));
  if (points.rows() < target) {
    return InvalidArgument("cloud has " + std::to_string(points.rows()) +
                           " points, a patch needs at least " + std::to_string(target));
  }
  std::vector<int32_t> all(static_cast<size_t>(points.rows()));
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int32_t>(i);
  std::vector<std::vector<int32_t>> patches;
  Split(points, std::move(all), target, &patches);
  return patches;
}

}  // namespace pointmark
