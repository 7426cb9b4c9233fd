#include "core/geometry/point_spacing.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace pointmark {

double MedianSpacing(const KdTree& tree, Eigen::Index max_samples) {
  const Eigen::Index n = tree.size();
  if (n < 2 || max_samples < 1) return 0;
  const Eigen::Index count = std::min(n, max_samples);
  std::vector<double> d(static_cast<size_t>(count));
  std::vector<Neighbor> nn;
  for (Eigen::Index i = 0; i < count; ++i) {
    // The first neighbour of a tree point is the point itself (or a duplicate).
    tree.Knn(tree.points().row(i * n / count).transpose(), 2, &nn);
    d[static_cast<size_t>(i)] = std::sqrt(nn.back().distance2);
  }
  const auto middle = d.begin() + count / 2;
  std::nth_element(d.begin(), middle, d.end());
  return *middle;
}

}  // namespace pointmark
