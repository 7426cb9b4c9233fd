#include "core/geometry/mls.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <optional>
#include <string>
#include <thread>

#include "base/cpu_count.h"
#include "core/geometry/point_spacing.h"

namespace pointmark {
namespace {

// Queries per unit of parallel work (and per cancellation poll).
constexpr Eigen::Index kBatch = 512;
constexpr int kMinNeighbors = 10;
constexpr int kMaxNeighbors = 40;
// Below this reciprocal condition number the height fit drops to a lower
// degree (neighbours nearly collinear).
constexpr double kMinRcond = 1e-10;

struct Plane {
  Eigen::Vector3d point;   // a point of the plane (weighted centroid)
  Eigen::Vector3d normal;  // unit
};

// Weighted least-squares plane of `neighbors` around `center`: through the
// weighted centroid, normal along the least-spread direction.
Plane FitPlane(const KdTree& surface, const std::vector<Neighbor>& neighbors,
               const Eigen::Vector3d& center, double inv_h2) {
  const Eigen::MatrixX3d& p = surface.points();
  double total = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();
  for (const Neighbor& n : neighbors) {
    const Eigen::Vector3d x = p.row(n.index).transpose() - center;
    const double w = std::exp(-x.squaredNorm() * inv_h2);
    total += w;
    mean += w * x;
    second += w * x * x.transpose();
  }
  mean /= total;
  const Eigen::Matrix3d covariance = second / total - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(covariance);
  return {center + mean, solver.eigenvectors().col(0).normalized()};
}

// The constant term of the least-squares fit restricted to the first
// `kTerms` basis functions, or nothing when that system is ill-posed.
template <int kTerms>
std::optional<double> SolveLeading(const Eigen::Matrix<double, 6, 6>& lower,
                                   const Eigen::Matrix<double, 6, 1>& rhs) {
  const Eigen::Matrix<double, kTerms, kTerms> a =
      lower.topLeftCorner<kTerms, kTerms>().template selfadjointView<Eigen::Lower>();
  const Eigen::LDLT<Eigen::Matrix<double, kTerms, kTerms>> ldlt(a);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > kMinRcond)) return std::nullopt;
  const Eigen::Matrix<double, kTerms, 1> c = ldlt.solve(rhs.template head<kTerms>());
  if (!c.allFinite()) return std::nullopt;
  return c(0);
}

// Height above the plane (u, v, n) at `origin` of the weighted polynomial fit
// of degree `degree` (1 or 2) to the neighbours, evaluated at the origin.
// Coordinates are scaled by 1/h for conditioning. Falls back to lower degrees
// when the fit is ill-posed; degree 0 is the weighted mean height.
double FitHeightAtOrigin(const KdTree& surface, const std::vector<Neighbor>& neighbors,
                         const Eigen::Vector3d& origin, const Eigen::Vector3d& normal, double h,
                         int degree) {
  const Eigen::MatrixX3d& p = surface.points();
  // Any orthonormal (u, v) spanning the plane: the height at the origin does
  // not depend on the choice.
  const Eigen::Vector3d u = normal.unitOrthogonal();
  const Eigen::Vector3d v = normal.cross(u);
  const double inv_h = 1 / h;
  Eigen::Matrix<double, 6, 6> normal_matrix = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  for (const Neighbor& n : neighbors) {
    const Eigen::Vector3d d = (p.row(n.index).transpose() - origin) * inv_h;
    const double x = d.dot(u), y = d.dot(v), z = d.dot(normal);
    const double w = std::exp(-d.squaredNorm());
    Eigen::Matrix<double, 6, 1> basis;
    basis << 1, x, y, x * x, x * y, y * y;
    normal_matrix.selfadjointView<Eigen::Lower>().rankUpdate(basis, w);
    rhs += (w * z) * basis;
  }
  if (degree >= 2 && neighbors.size() >= 6) {
    if (const auto a0 = SolveLeading<6>(normal_matrix, rhs)) return *a0 * h;
  }
  if (neighbors.size() >= 3) {
    if (const auto a0 = SolveLeading<3>(normal_matrix, rhs)) return *a0 * h;
  }
  return rhs(0) / normal_matrix(0, 0) * h;
}

// Levin's projection of one query; `neighbors` are its k nearest surface points.
Eigen::Vector3d ProjectOne(const Eigen::Vector3d& query, const KdTree& surface,
                           const std::vector<Neighbor>& neighbors, const MlsOptions& options) {
  const double h = options.bandwidth_factor * std::sqrt(neighbors.back().distance2);
  if (!(h > 0)) return surface.points().row(neighbors.front().index).transpose();
  const double inv_h2 = 1 / (h * h);
  // Step 1: the reference plane. Levin centres the weights on the foot point r
  // of the query on the plane itself; one re-centring from the query gets
  // close to that fixed point (the query is near the surface).
  Plane plane = FitPlane(surface, neighbors, query, inv_h2);
  Eigen::Vector3d foot = query - (query - plane.point).dot(plane.normal) * plane.normal;
  plane = FitPlane(surface, neighbors, foot, inv_h2);
  foot = query - (query - plane.point).dot(plane.normal) * plane.normal;
  // Step 2: the polynomial height over the plane, evaluated under the foot.
  const double height =
      FitHeightAtOrigin(surface, neighbors, foot, plane.normal, h, options.polynomial_degree);
  return foot + height * plane.normal;
}

Status Validate(const Eigen::MatrixX3d& queries, const KdTree& surface, const MlsOptions& options) {
  if (queries.rows() == 0) return InvalidArgument("MLS projection needs at least one query");
  if (surface.size() < 3) {
    return InvalidArgument("MLS surface has " + std::to_string(surface.size()) +
                           " points, needs at least 3");
  }
  if (options.neighbors != 0 && options.neighbors < 3) {
    return InvalidArgument("MLS neighbors must be 0 (auto) or >= 3, got " +
                           std::to_string(options.neighbors));
  }
  if (!(options.coverage_radius >= 0) || !std::isfinite(options.coverage_radius)) {
    return InvalidArgument("MLS coverage_radius must be >= 0, got " +
                           std::to_string(options.coverage_radius));
  }
  if (options.polynomial_degree < 1 || options.polynomial_degree > 2) {
    return InvalidArgument("MLS polynomial_degree must be 1 or 2, got " +
                           std::to_string(options.polynomial_degree));
  }
  if (!(options.bandwidth_factor > 0) || !std::isfinite(options.bandwidth_factor)) {
    return InvalidArgument("MLS bandwidth_factor must be > 0, got " +
                           std::to_string(options.bandwidth_factor));
  }
  if (!(options.query_spacing >= 0) || !std::isfinite(options.query_spacing)) {
    return InvalidArgument("MLS query_spacing must be >= 0, got " +
                           std::to_string(options.query_spacing));
  }
  if (options.threads < 0) {
    return InvalidArgument("MLS threads must be >= 0, got " + std::to_string(options.threads));
  }
  if (!queries.allFinite()) {
    for (Eigen::Index i = 0; i < queries.rows(); ++i) {
      if (!queries.row(i).allFinite()) {
        return InvalidArgument("MLS query " + std::to_string(i) + " has a non-finite coordinate");
      }
    }
  }
  return Status::Ok();
}

// Runs body(begin, end) over [0, n) in batches on `threads` threads; stops
// early (returning false) when `progress` asks to.
template <typename Body>
bool ParallelBatches(Eigen::Index n, int threads, const Progress& progress, std::string_view stage,
                     const Body& body) {
  const Eigen::Index batches = (n + kBatch - 1) / kBatch;
  std::atomic<Eigen::Index> next{0};
  std::atomic<Eigen::Index> done{0};
  std::atomic<bool> stop{false};
  const auto worker = [&] {
    while (!stop.load(std::memory_order_relaxed)) {
      const Eigen::Index b = next.fetch_add(1);
      if (b >= batches) return;
      if (progress.Cancelled()) {
        stop = true;
        return;
      }
      body(b * kBatch, std::min(n, (b + 1) * kBatch));
      progress.Report(stage,
                      static_cast<double>(done.fetch_add(1) + 1) / static_cast<double>(batches));
    }
  };
  const int count = static_cast<int>(std::min<Eigen::Index>(threads, batches));
  std::vector<std::thread> pool;
  for (int t = 1; t < count; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  return !stop.load();
}

int ResolveThreads(int threads) {
  if (threads > 0) return threads;
  return AvailableCpus();
}

}  // namespace

Result<MlsProjection> ProjectOntoSurface(const Eigen::MatrixX3d& queries, const KdTree& surface,
                                         const MlsOptions& options, const Progress& progress) {
  PM_RETURN_IF_ERROR(Validate(queries, surface, options));
  MlsProjection out;
  out.neighbors_used = options.neighbors;
  out.coverage_radius = options.coverage_radius;
  if (options.neighbors == 0 || options.coverage_radius == 0) {
    const double surface_spacing = MedianSpacing(surface);
    double query_spacing = options.query_spacing > 0 ? options.query_spacing : surface_spacing;
    if (options.query_spacing == 0 && queries.rows() >= 2) {
      PM_ASSIGN_OR_RETURN(KdTree query_tree, KdTree::Build(queries));
      query_spacing = MedianSpacing(query_tree);
    }
    if (options.neighbors == 0) {
      const double ratio = surface_spacing > 0 ? query_spacing / surface_spacing : 1.0;
      const double k = std::round(kMlsReferenceNeighbors * ratio * ratio);
      out.neighbors_used = static_cast<int>(std::clamp<double>(k, kMinNeighbors, kMaxNeighbors));
    }
    if (options.coverage_radius == 0) {
      out.coverage_radius = std::max(3 * query_spacing, 2 * surface_spacing);
    }
  }
  out.neighbors_used = static_cast<int>(std::min<Eigen::Index>(out.neighbors_used, surface.size()));

  out.points = queries;
  out.covered.assign(static_cast<size_t>(queries.rows()), 0);
  const double radius2 = out.coverage_radius * out.coverage_radius;
  const int k = out.neighbors_used;
  const bool finished = ParallelBatches(
      queries.rows(), ResolveThreads(options.threads), progress, "mls",
      [&](Eigen::Index begin, Eigen::Index end) {
        std::vector<Neighbor> neighbors;
        for (Eigen::Index i = begin; i < end; ++i) {
          const Eigen::Vector3d q = queries.row(i).transpose();
          surface.Knn(q, k, &neighbors);
          if (neighbors.front().distance2 > radius2) continue;
          out.covered[static_cast<size_t>(i)] = 1;
          out.points.row(i) = ProjectOne(q, surface, neighbors, options).transpose();
        }
      });
  if (!finished) return Cancelled("MLS projection cancelled");
  return out;
}

Eigen::MatrixX3d InterpolateAttributes(const Eigen::MatrixX3d& queries, const KdTree& surface,
                                       const Eigen::MatrixX3d& surface_attributes, int k) {
  const int neighbors_wanted =
      static_cast<int>(std::clamp<Eigen::Index>(k, 1, std::max<Eigen::Index>(1, surface.size())));
  Eigen::MatrixX3d out(queries.rows(), 3);
  std::vector<Neighbor> neighbors;
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    surface.Knn(queries.row(i).transpose(), neighbors_wanted, &neighbors);
    if (neighbors.front().distance2 == 0) {
      out.row(i) = surface_attributes.row(neighbors.front().index);
      continue;
    }
    Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
    double total = 0;
    for (const Neighbor& n : neighbors) {
      const double w = 1 / std::sqrt(n.distance2);
      sum += w * surface_attributes.row(n.index);
      total += w;
    }
    out.row(i) = sum / total;
  }
  return out;
}

Result<Eigen::MatrixX3d> ProjectOntoOwnSurface(const Eigen::MatrixX3d& points, int threads) {
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(points));
  MlsOptions options;
  options.threads = threads;
  // Queries and surface are the same points: one tree and one spacing serve
  // both (ProjectOntoSurface would build a second tree to measure it).
  options.query_spacing = MedianSpacing(tree);
  PM_ASSIGN_OR_RETURN(MlsProjection projection, ProjectOntoSurface(points, tree, options));
  return std::move(projection.points);
}

}  // namespace pointmark
