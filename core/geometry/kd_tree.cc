#include "core/geometry/kd_tree.h"

#include <nanoflann.hpp>
#include <string>

namespace pointmark {
namespace {

// nanoflann dataset adaptor over a column-major N x 3 matrix.
struct MatrixAdaptor {
  const Eigen::MatrixX3d* points;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points->rows()); }
  double kdtree_get_pt(size_t i, size_t dim) const {
    return (*points)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(dim));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Tree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, MatrixAdaptor>,
                                        MatrixAdaptor, 3, size_t>;

}  // namespace

struct KdTree::Impl {
  Eigen::MatrixX3d points;
  MatrixAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

KdTree::KdTree(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;
KdTree::~KdTree() = default;

Result<KdTree> KdTree::Build(const Eigen::MatrixX3d& points) {
  if (points.rows() == 0) return InvalidArgument("kd-tree needs at least one point");
  if (!points.allFinite()) {
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      if (!points.row(i).allFinite()) {
        return InvalidArgument("point " + std::to_string(i) + " has a non-finite coordinate");
      }
    }
  }
  auto impl = std::make_unique<Impl>();
  impl->points = points;
  impl->adaptor.points = &impl->points;
  impl->tree =
      std::make_unique<Tree>(3, impl->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  impl->tree->buildIndex();
  return KdTree(std::move(impl));
}

Eigen::Index KdTree::size() const { return impl_->points.rows(); }
const Eigen::MatrixX3d& KdTree::points() const { return impl_->points; }

void KdTree::Knn(const Eigen::Vector3d& query, int k, std::vector<Neighbor>* out) const {
  out->clear();
  if (k <= 0) return;
  const size_t n = std::min<size_t>(static_cast<size_t>(k), static_cast<size_t>(size()));
  std::vector<size_t> idx(n);
  std::vector<double> d2(n);
  const size_t found = impl_->tree->knnSearch(query.data(), n, idx.data(), d2.data());
  out->reserve(found);
  for (size_t i = 0; i < found; ++i) out->push_back({static_cast<int>(idx[i]), d2[i]});
}

std::vector<Neighbor> KdTree::Knn(const Eigen::Vector3d& query, int k) const {
  std::vector<Neighbor> out;
  Knn(query, k, &out);
  return out;
}

Neighbor KdTree::Nearest(const Eigen::Vector3d& query) const {
  size_t idx = 0;
  double d2 = 0;
  impl_->tree->knnSearch(query.data(), 1, &idx, &d2);
  return {static_cast<int>(idx), d2};
}

std::vector<Neighbor> KdTree::Radius(const Eigen::Vector3d& query, double radius) const {
  std::vector<std::pair<size_t, double>> found;
  nanoflann::SearchParams params;
  params.sorted = true;
  // nanoflann's L2 metric compares squared distances.
  impl_->tree->radiusSearch(query.data(), radius * radius, found, params);
  std::vector<Neighbor> out;
  out.reserve(found.size());
  for (const auto& [i, d2] : found) out.push_back({static_cast<int>(i), d2});
  return out;
}

}  // namespace pointmark
