// Exact nearest-neighbour queries on a fixed 3D point set.
//
// Hides nanoflann behind a small interface. Build once, query from any number
// of threads concurrently (queries are const and allocate only their outputs).
// The tree keeps its own copy of the points, so the input may be discarded.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "base/status.h"

namespace pointmark {

struct Neighbor {
  int index;         // row in the point set given to Build()
  double distance2;  // squared Euclidean distance, in the points' units squared
};

class KdTree {
 public:
  // Fails on an empty point set or non-finite coordinates.
  static Result<KdTree> Build(const Eigen::MatrixX3d& points);

  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;
  ~KdTree();

  Eigen::Index size() const;
  const Eigen::MatrixX3d& points() const;

  // The min(k, size()) nearest points to `query`, closest first. Ties are
  // broken by the tree's traversal order (deterministic for a given input).
  std::vector<Neighbor> Knn(const Eigen::Vector3d& query, int k) const;
  // Same, writing into `out` (cleared first) to avoid allocation in loops.
  void Knn(const Eigen::Vector3d& query, int k, std::vector<Neighbor>* out) const;
  // The single nearest point.
  Neighbor Nearest(const Eigen::Vector3d& query) const;
  // All points within `radius` (inclusive), closest first.
  std::vector<Neighbor> Radius(const Eigen::Vector3d& query, double radius) const;

 private:
  struct Impl;
  explicit KdTree(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pointmark
