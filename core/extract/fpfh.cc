#include "core/extract/fpfh.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

#include "base/parallel.h"
#include "core/geometry/normals.h"
#include "core/geometry/pca.h"

namespace pointmark {
namespace {

constexpr int kBinsPerFeature = kFpfhBins / 3;
constexpr double kHalfPi = 1.57079632679489661923;
constexpr size_t kBlock = 256;  // points per parallel work unit
// A cloud whose PCA spread along an axis is below this fraction of the
// largest is degenerate (collinear: the second axis; coplanar: the third).
constexpr double kDegenerateSpread = 1e-3;

int Bin(double value, double range) {
  const int b = static_cast<int>(value / range * kBinsPerFeature);
  return std::clamp(b, 0, kBinsPerFeature - 1);
}

// Adds the sign-invariant pair features of (p, q) to `histogram` (see fpfh.h).
void AddPair(const Eigen::Vector3d& p, const Eigen::Vector3d& np, const Eigen::Vector3d& q,
             const Eigen::Vector3d& nq, double* histogram, int* pairs) {
  Eigen::Vector3d d = q - p;
  const double length = d.norm();
  if (!(length > 0)) return;
  d /= length;
  const Eigen::Vector3d* ns = &np;
  const Eigen::Vector3d* nt = &nq;
  if (std::abs(np.dot(d)) > std::abs(nq.dot(d))) {
    std::swap(ns, nt);
    d = -d;
  }
  const Eigen::Vector3d& u = *ns;
  Eigen::Vector3d v = u.cross(d);
  const double v_norm = v.norm();
  if (!(v_norm > 1e-12)) return;  // both normals along d: the frame is undefined
  v /= v_norm;
  const Eigen::Vector3d w = u.cross(v);
  const double alpha = std::abs(v.dot(*nt));
  const double phi = std::abs(u.dot(d));
  const double theta = std::atan2(std::abs(w.dot(*nt)), std::abs(u.dot(*nt)));
  histogram[Bin(alpha, 1.0)] += 1;
  histogram[kBinsPerFeature + Bin(phi, 1.0)] += 1;
  histogram[2 * kBinsPerFeature + Bin(theta, kHalfPi)] += 1;
  ++*pairs;
}

}  // namespace

Result<Eigen::MatrixX3d> VoxelDownsample(const Eigen::MatrixX3d& points, double voxel) {
  if (points.rows() == 0) return InvalidArgument("voxel downsampling needs at least one point");
  if (!points.allFinite()) return InvalidArgument("voxel downsampling: a coordinate is not finite");
  if (!(voxel > 0) || !std::isfinite(voxel)) {
    return InvalidArgument("voxel size must be > 0, got " + FormatNumber(voxel));
  }
  const Eigen::RowVector3d low = points.colwise().minCoeff();
  const Eigen::RowVector3d cells = (points.colwise().maxCoeff() - low) / voxel;
  constexpr double kMaxCells = 2097152;  // 2^21: three indices fit in 63 bits
  if (cells.maxCoeff() >= kMaxCells) {
    return InvalidArgument("voxel size " + FormatNumber(voxel) + " gives " +
                           FormatNumber(std::floor(cells.maxCoeff()) + 1) +
                           " cells along an axis, more than 2097152");
  }
  const Eigen::Index n = points.rows();
  std::vector<std::pair<uint64_t, Eigen::Index>> keys(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    uint64_t key = 0;
    for (int c = 0; c < 3; ++c) {
      const auto cell = static_cast<uint64_t>(
          std::min(std::floor((points(i, c) - low(c)) / voxel), kMaxCells - 1));
      key = (key << 21) | cell;
    }
    keys[static_cast<size_t>(i)] = {key, i};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<Eigen::Vector3d> centroids;
  for (size_t begin = 0; begin < keys.size();) {
    size_t end = begin;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    while (end < keys.size() && keys[end].first == keys[begin].first) {
      sum += points.row(keys[end].second).transpose();
      ++end;
    }
    centroids.push_back(sum / static_cast<double>(end - begin));
    begin = end;
  }
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(centroids.size()), 3);
  for (size_t i = 0; i < centroids.size(); ++i) {
    out.row(static_cast<Eigen::Index>(i)) = centroids[i].transpose();
  }
  return out;
}

Result<FpfhMatrix> ComputeFpfh(const KdTree& tree, const Eigen::MatrixX3d& normals, double radius,
                               int threads, const Progress& progress) {
  if (normals.rows() != tree.size()) {
    return InvalidArgument("FPFH needs one normal per point: " + std::to_string(normals.rows()) +
                           " normals for " + std::to_string(tree.size()) + " points");
  }
  if (!(radius > 0) || !std::isfinite(radius)) {
    return InvalidArgument("FPFH radius must be > 0, got " + FormatNumber(radius));
  }
  const Eigen::MatrixX3d& points = tree.points();
  const auto n = static_cast<size_t>(tree.size());
  const size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<std::vector<Neighbor>> neighbors(n);
  Eigen::Matrix<double, Eigen::Dynamic, kFpfhBins, Eigen::RowMajor> spfh(tree.size(), kFpfhBins);
  spfh.setZero();
  // Pass 1: neighbourhoods and simplified histograms (SPFH).
  PM_RETURN_IF_ERROR(ParallelFor(
      blocks, threads,
      [&](size_t block) -> Status {
        for (size_t i = block * kBlock; i < std::min(n, (block + 1) * kBlock); ++i) {
          const auto row = static_cast<Eigen::Index>(i);
          const Eigen::Vector3d p = points.row(row).transpose();
          const Eigen::Vector3d np = normals.row(row).transpose();
          std::vector<Neighbor> found = tree.Radius(p, radius);
          found.erase(std::remove_if(found.begin(), found.end(),
                                     [&](const Neighbor& k) { return k.index == row; }),
                      found.end());
          std::array<double, kFpfhBins> h{};
          int pairs = 0;
          for (const Neighbor& k : found) {
            AddPair(p, np, points.row(k.index).transpose(), normals.row(k.index).transpose(),
                    h.data(), &pairs);
          }
          if (pairs > 0) {
            for (int b = 0; b < kFpfhBins; ++b) spfh(row, b) = h[static_cast<size_t>(b)] / pairs;
          }
          neighbors[i] = std::move(found);
        }
        return Status::Ok();
      },
      progress));
  // Pass 2: each point's SPFH plus its neighbours', weighted by inverse distance.
  FpfhMatrix fpfh(tree.size(), kFpfhBins);
  PM_RETURN_IF_ERROR(ParallelFor(
      blocks, threads,
      [&](size_t block) -> Status {
        for (size_t i = block * kBlock; i < std::min(n, (block + 1) * kBlock); ++i) {
          const auto row = static_cast<Eigen::Index>(i);
          Eigen::Matrix<double, 1, kFpfhBins> h = Eigen::Matrix<double, 1, kFpfhBins>::Zero();
          for (const Neighbor& k : neighbors[i]) {
            const double weight = radius / std::max(std::sqrt(k.distance2), radius / 10);
            h += weight * spfh.row(k.index);
          }
          if (!neighbors[i].empty()) h /= static_cast<double>(neighbors[i].size());
          h += spfh.row(row);
          for (int f = 0; f < 3; ++f) {
            auto segment = h.segment<kBinsPerFeature>(f * kBinsPerFeature);
            const double sum = segment.sum();
            if (sum > 0) segment *= 100 / sum;
          }
          fpfh.row(row) = h.cast<float>();
        }
        return Status::Ok();
      },
      progress));
  return fpfh;
}

void MapToHellinger(float* data, size_t rows) {
  const size_t n = rows * static_cast<size_t>(kFpfhBins);
  for (size_t i = 0; i < n; ++i) data[i] = std::sqrt(std::max(0.0f, data[i]) / 100.0f);
}

Result<DescribedCloud> DescribeCloud(const Eigen::MatrixX3d& cloud, double voxel,
                                     const DescribeOptions& options, std::string_view which,
                                     const Progress& progress) {
  DescribedCloud d;
  PM_ASSIGN_OR_RETURN(d.points, VoxelDownsample(cloud, voxel));
  if (d.points.rows() < options.min_points) {
    return FailedPrecondition(std::string(which) + " has " + std::to_string(d.points.rows()) +
                              " points after downsampling (voxel " + FormatNumber(voxel) +
                              "), needs " + std::to_string(options.min_points));
  }
  if (options.max_points > 0 && d.points.rows() > options.max_points) return d;
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(d.points));
  PM_ASSIGN_OR_RETURN(Eigen::MatrixX3d normals, EstimateNormals(tree, options.normal_neighbors));
  PM_ASSIGN_OR_RETURN(d.fpfh, ComputeFpfh(tree, normals, options.feature_radius_voxels * voxel,
                                          options.threads, progress));
  return d;
}

Status CheckDescribable(const Eigen::MatrixX3d& points, std::string_view which) {
  if (points.rows() < 3) {
    return FailedPrecondition(std::string(which) + " has " + std::to_string(points.rows()) +
                              " points, needs at least 3");
  }
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite()) {
      return InvalidArgument(std::string(which) + " point " + std::to_string(i) +
                             " has a non-finite coordinate");
    }
  }
  const PcaFrame frame = ComputePcaFrame(points);
  const Eigen::Vector3d spread = frame.eigenvalues.cwiseMax(0).cwiseSqrt();
  if (!(spread(0) > 0)) return FailedPrecondition(std::string(which) + " points all coincide");
  for (int axis : {1, 2}) {
    if (spread(axis) < kDegenerateSpread * spread(0)) {
      return FailedPrecondition(std::string(which) +
                                (axis == 1 ? " is collinear" : " is coplanar") +
                                ": PCA spread ratio " + FormatNumber(spread(axis) / spread(0)) +
                                " < " + FormatNumber(kDegenerateSpread));
    }
  }
  return Status::Ok();
}

}  // namespace pointmark
