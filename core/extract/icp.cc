#include "core/extract/icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "core/geometry/point_cloud.h"

namespace pointmark {
namespace {

Eigen::Vector3d SingularValues(const Eigen::Matrix3d& m) {
  return Eigen::JacobiSVD<Eigen::Matrix3d>(m).singularValues();
}

// Neighbours used to estimate a fixed point's normal.
constexpr int kNormalNeighbors = 10;

// Unit normals of the fixed points, estimated on first use (PCA of the
// kNormalNeighbors nearest points): ICP touches only a fraction of the set.
class LazyNormals {
 public:
  explicit LazyNormals(const KdTree& tree)
      : tree_(tree), normals_(static_cast<size_t>(tree.size())), known_(normals_.size(), 0) {}

  const Eigen::Vector3d& At(int index) {
    if (!known_[static_cast<size_t>(index)]) {
      tree_.Knn(tree_.points().row(index).transpose(), kNormalNeighbors, &scratch_);
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (const Neighbor& n : scratch_) mean += tree_.points().row(n.index).transpose();
      mean /= static_cast<double>(scratch_.size());
      Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
      for (const Neighbor& n : scratch_) {
        const Eigen::Vector3d d = tree_.points().row(n.index).transpose() - mean;
        covariance += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
      solver.computeDirect(covariance);
      normals_[static_cast<size_t>(index)] = solver.eigenvectors().col(0).normalized();
      known_[static_cast<size_t>(index)] = 1;
    }
    return normals_[static_cast<size_t>(index)];
  }

 private:
  const KdTree& tree_;
  std::vector<Eigen::Vector3d> normals_;
  std::vector<uint8_t> known_;
  std::vector<Neighbor> scratch_;
};

struct Pair {
  int moving;  // row of the moving set
  int fixed;   // index in the fixed tree
};

// Every moved row paired with its nearest fixed point, keeping the
// `fraction` closest pairs (ties broken by row, so the choice is deterministic).
std::vector<Pair> TrimmedPairs(const KdTree& fixed, const Eigen::MatrixX3d& moved,
                               double fraction) {
  const Eigen::Index n = moved.rows();
  std::vector<Neighbor> nearest(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) nearest[i] = fixed.Nearest(moved.row(i).transpose());
  std::vector<int> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  const auto keep = static_cast<Eigen::Index>(std::clamp<double>(
      std::ceil(fraction * static_cast<double>(n)), 1.0, static_cast<double>(n)));
  std::nth_element(order.begin(), order.begin() + (keep - 1), order.end(), [&](int a, int b) {
    return nearest[a].distance2 < nearest[b].distance2 ||
           (nearest[a].distance2 == nearest[b].distance2 && a < b);
  });
  std::vector<Pair> pairs(static_cast<size_t>(keep));
  for (Eigen::Index j = 0; j < keep; ++j) {
    const int i = order[static_cast<size_t>(j)];
    pairs[static_cast<size_t>(j)] = {i, nearest[static_cast<size_t>(i)].index};
  }
  return pairs;
}

// One Gauss-Newton step of point-to-plane ICP: the small update U of the
// model's kind minimising sum ((U(m_i) - q_i) . n_i)^2 over the pairs, with
// m_i the moved point, q_i its fixed partner and n_i the fixed normal.
// Point-to-plane lets the surfaces slide into place where point-to-point
// pairing stalls one spacing short (a stable but wrong pairing).
// U(x) = x + omega x (x - c) + delta (x - c) + tau (rigid / similarity) or
// x + B (x - c) + tau (affine), c the pairs' centroid; the rotation is then
// made exact. Returns U composed with `current`.
Result<AffineTransform> PointToPlaneStep(IcpModel model, const AffineTransform& current,
                                         const Eigen::MatrixX3d& moved, const KdTree& fixed,
                                         LazyNormals& normals, const std::vector<Pair>& pairs) {
  const int unknowns = model == IcpModel::kAffine ? 12 : model == IcpModel::kSimilarity ? 7 : 6;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const Pair& p : pairs) c += moved.row(p.moving).transpose();
  c /= static_cast<double>(pairs.size());
  double spread = 0;
  for (const Pair& p : pairs) spread += (moved.row(p.moving).transpose() - c).squaredNorm();
  // Lever arms are divided by their RMS length so all columns are comparable.
  const double length = std::sqrt(spread / static_cast<double>(pairs.size()));
  if (!(length > 0)) return InvalidArgument("ICP pairs coincide");
  Eigen::MatrixXd jtj = Eigen::MatrixXd::Zero(unknowns, unknowns);
  Eigen::VectorXd jtr = Eigen::VectorXd::Zero(unknowns);
  Eigen::VectorXd row(unknowns);
  for (const Pair& p : pairs) {
    const Eigen::Vector3d m = moved.row(p.moving).transpose();
    const Eigen::Vector3d& n = normals.At(p.fixed);
    const Eigen::Vector3d a = (m - c) / length;
    const double residual = (m - fixed.points().row(p.fixed).transpose()).dot(n);
    if (model == IcpModel::kAffine) {
      for (int j = 0; j < 3; ++j) row.segment<3>(3 * j) = n(j) * a;
      row.tail<3>() = n;
    } else {
      row.head<3>() = a.cross(n);
      row.segment<3>(3) = n;
      if (model == IcpModel::kSimilarity) row(6) = a.dot(n);
    }
    jtj.selfadjointView<Eigen::Lower>().rankUpdate(row);
    jtr += residual * row;
  }
  jtj = jtj.selfadjointView<Eigen::Lower>();
  // A whisper of damping keeps directions the pairs do not constrain (a flat
  // patch sliding in its plane) at zero instead of singular.
  jtj.diagonal().array() += 1e-12 * jtj.trace() / unknowns;
  const Eigen::VectorXd x = -jtj.ldlt().solve(jtr);
  if (!x.allFinite()) return InvalidArgument("ICP step is not finite");

  AffineTransform update;
  if (model == IcpModel::kAffine) {
    Eigen::Matrix3d b;
    for (int j = 0; j < 3; ++j) b.row(j) = x.segment<3>(3 * j).transpose() / length;
    update.linear = Eigen::Matrix3d::Identity() + b;
    update.translation = x.tail<3>() - b * c;
  } else {
    const Eigen::Vector3d omega = x.head<3>() / length;
    const double angle = omega.norm();
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    if (angle > 0) rotation = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
    const double scale = model == IcpModel::kSimilarity ? 1 + x(6) / length : 1.0;
    update.linear = scale * rotation;
    update.translation = c + x.segment<3>(3) - update.linear * c;
  }
  return update.Compose(current);
}

}  // namespace

Eigen::VectorXd NearestDistances2(const KdTree& fixed, const Eigen::MatrixX3d& moved) {
  Eigen::VectorXd d2(moved.rows());
  for (Eigen::Index i = 0; i < moved.rows(); ++i) {
    d2(i) = fixed.Nearest(moved.row(i).transpose()).distance2;
  }
  return d2;
}

double TrimmedRms(const Eigen::VectorXd& distances2, double fraction) {
  const Eigen::Index n = distances2.size();
  if (n == 0) return 0;
  std::vector<double> d(distances2.data(), distances2.data() + n);
  const auto keep = static_cast<Eigen::Index>(std::clamp<double>(
      std::ceil(fraction * static_cast<double>(n)), 1.0, static_cast<double>(n)));
  std::nth_element(d.begin(), d.begin() + (keep - 1), d.end());
  double sum = 0;
  for (Eigen::Index i = 0; i < keep; ++i) sum += d[static_cast<size_t>(i)];
  return std::sqrt(sum / static_cast<double>(keep));
}

Result<IcpResult> RefineByIcp(const KdTree& fixed, const Eigen::MatrixX3d& moving,
                              const AffineTransform& initial, const IcpOptions& options,
                              const Progress& progress) {
  if (moving.rows() < 4) {
    return InvalidArgument("ICP needs at least 4 moving points, got " +
                           std::to_string(moving.rows()));
  }
  if (options.iterations < 0) {
    return InvalidArgument("ICP iterations must be >= 0, got " +
                           std::to_string(options.iterations));
  }
  if (!(options.trim_fraction > 0 && options.trim_fraction <= 1)) {
    return InvalidArgument("ICP trim fraction must be in (0, 1], got " +
                           std::to_string(options.trim_fraction));
  }
  if (!(options.max_scale_change >= 1)) {
    return InvalidArgument("ICP max scale change must be >= 1, got " +
                           std::to_string(options.max_scale_change));
  }
  const double tolerance = options.tolerance * ComputeBoundingBox(fixed.points()).Diagonal();
  const Eigen::Vector3d initial_sigma = SingularValues(initial.linear);

  IcpResult result;
  result.transform = initial;
  Eigen::MatrixX3d moved = initial.Apply(moving);
  LazyNormals normals(fixed);
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    if (progress.Cancelled()) return Cancelled("registration cancelled");
    const std::vector<Pair> pairs = TrimmedPairs(fixed, moved, options.trim_fraction);
    Result<AffineTransform> next =
        PointToPlaneStep(options.model, result.transform, moved, fixed, normals, pairs);
    if (!next.ok()) break;  // degenerate pairing: keep the last good transform
    const Eigen::Vector3d ratio = SingularValues(next->linear).cwiseQuotient(initial_sigma);
    if (ratio.maxCoeff() > options.max_scale_change ||
        ratio.minCoeff() < 1 / options.max_scale_change) {
      result.scale_guard_hit = true;
      break;
    }
    Eigen::MatrixX3d next_moved = next->Apply(moving);
    const double step = (next_moved - moved).rowwise().norm().maxCoeff();
    result.transform = *next;
    moved = std::move(next_moved);
    result.iterations = iteration + 1;
    if (step <= tolerance) break;
  }
  result.rms = TrimmedRms(NearestDistances2(fixed, moved), options.trim_fraction);
  return result;
}

Eigen::MatrixX3d NearRows(const KdTree& fixed, const Eigen::MatrixX3d& points,
                          const AffineTransform& transform, double radius) {
  const Eigen::VectorXd d2 = NearestDistances2(fixed, transform.Apply(points));
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < d2.size(); ++i) {
    if (d2(i) <= radius * radius) rows.push_back(i);
  }
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = points.row(rows[i]);
  return out;
}

}  // namespace pointmark
