#include "core/geometry/mls.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/geometry/point_spacing.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Nearly uniform points on the unit sphere.
Eigen::MatrixX3d Sphere(int n) { return testing::FibonacciSphere(n); }

// Random unit vectors, each pushed radially by up to +-`offset`.
Eigen::MatrixX3d NearSphere(int n, double offset, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> push(-offset, offset);
  Eigen::MatrixX3d q(n, 3);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    q.row(i) = ((1 + push(rng)) * d).transpose();
  }
  return q;
}

KdTree Tree(const Eigen::MatrixX3d& points) { return std::move(KdTree::Build(points)).value(); }

TEST(MlsTest, ProjectsOntoSphere) {
  const int n = 20000;
  const KdTree surface = Tree(Sphere(n));
  const double spacing = std::sqrt(4 * kPi / n);
  const Eigen::MatrixX3d queries = NearSphere(2000, 0.3 * spacing, 1);
  for (int neighbors : {0, 16, 30}) {
    MlsOptions options;
    options.neighbors = neighbors;
    auto r = ProjectOntoSurface(queries, surface, options);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ASSERT_EQ(r->points.rows(), queries.rows());
    for (Eigen::Index i = 0; i < queries.rows(); ++i) {
      ASSERT_TRUE(r->covered[static_cast<size_t>(i)]) << i;
      const Eigen::Vector3d p = r->points.row(i).transpose();
      EXPECT_NEAR(p.norm(), 1, 2e-5) << "query " << i << " k " << neighbors;
      // MLS moves a near-surface point (almost) along the normal.
      const Eigen::Vector3d q = queries.row(i).transpose();
      EXPECT_LT((p - q.normalized()).norm(), 0.05 * spacing) << i;
    }
  }
}

TEST(MlsTest, ProjectsOntoParaboloid) {
  // z = 0.3 (x^2 - y^2) + 0.2 x y on a jittered grid; queries lifted off it.
  const auto height = [](double x, double y) { return 0.3 * (x * x - y * y) + 0.2 * x * y; };
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const int side = 120;
  const double step = 2.0 / (side - 1);
  Eigen::MatrixX3d grid(side * side, 3);
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j) {
      const double x = -1 + step * (i + jitter(rng)), y = -1 + step * (j + jitter(rng));
      grid.row(i * side + j) << x, y, height(x, y);
    }
  }
  const KdTree surface = Tree(grid);
  std::uniform_real_distribution<double> inside(-0.7, 0.7);
  std::uniform_real_distribution<double> lift(-0.3 * step, 0.3 * step);
  Eigen::MatrixX3d queries(1000, 3);
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const double x = inside(rng), y = inside(rng);
    queries.row(i) << x, y, height(x, y) + lift(rng);
  }
  auto r = ProjectOntoSurface(queries, surface, {});
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const Eigen::Vector3d p = r->points.row(i).transpose();
    EXPECT_NEAR(p.z(), height(p.x(), p.y()), 1e-5) << "query " << i;
  }
}

TEST(MlsTest, SurfacePointOnPlaneStaysPut) {
  // A tilted plane: every fit is exact, so a query on it does not move.
  const Eigen::Vector3d u = Eigen::Vector3d(1, 0.5, -0.2).normalized();
  const Eigen::Vector3d v = u.cross(Eigen::Vector3d(0.3, 1, 0.4)).normalized();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> coord(-1, 1);
  Eigen::MatrixX3d plane(4000, 3);
  for (Eigen::Index i = 0; i < plane.rows(); ++i) {
    plane.row(i) = (coord(rng) * u + coord(rng) * v + Eigen::Vector3d(0.1, 0.2, 0.3)).transpose();
  }
  const KdTree surface = Tree(plane);
  const Eigen::MatrixX3d queries = plane.topRows(200);
  auto r = ProjectOntoSurface(queries, surface, {});
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r->points - queries).cwiseAbs().maxCoeff(), 1e-12);
  // Off the plane, a query lands on its orthogonal foot.
  const Eigen::Vector3d normal = u.cross(v);
  const Eigen::MatrixX3d lifted = queries.rowwise() + 0.01 * normal.transpose();
  auto off = ProjectOntoSurface(lifted, surface, {});
  ASSERT_TRUE(off.ok());
  EXPECT_LT((off->points - queries).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(MlsTest, QueriesFarFromACroppedSurfaceAreNotCovered) {
  const int n = 20000;
  const Eigen::MatrixX3d sphere = Sphere(n);
  std::vector<int> upper;
  for (int i = 0; i < n; ++i) {
    if (sphere(i, 2) > 0) upper.push_back(i);
  }
  Eigen::MatrixX3d half(static_cast<Eigen::Index>(upper.size()), 3);
  for (size_t i = 0; i < upper.size(); ++i)
    half.row(static_cast<Eigen::Index>(i)) = sphere.row(upper[i]);
  const KdTree surface = Tree(half);
  const Eigen::MatrixX3d queries = Sphere(5000);
  auto r = ProjectOntoSurface(queries, surface, {});
  ASSERT_TRUE(r.ok());
  const double margin = r->coverage_radius;
  EXPECT_GT(margin, 0);
  int far = 0, near = 0;
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const double z = queries(i, 2);
    if (z < -margin) {
      ++far;
      EXPECT_EQ(r->covered[static_cast<size_t>(i)], 0) << i;
      EXPECT_EQ(r->points.row(i), queries.row(i)) << "uncovered rows stay unchanged";
    } else if (z > 0) {
      ++near;
      EXPECT_EQ(r->covered[static_cast<size_t>(i)], 1) << i;
    }
  }
  EXPECT_GT(far, 2000);
  EXPECT_GT(near, 2000);
}

TEST(MlsTest, AdaptsNeighboursToDensity) {
  const KdTree dense = Tree(Sphere(20000));
  const KdTree sparse = Tree(Sphere(2000));
  const Eigen::MatrixX3d queries = Sphere(20000);
  auto same = ProjectOntoSurface(queries, dense, {});
  auto thinned = ProjectOntoSurface(queries, sparse, {});
  ASSERT_TRUE(same.ok() && thinned.ok());
  // Same density: the reference count; a 10x sparser surface: the floor.
  EXPECT_NEAR(same->neighbors_used, kMlsReferenceNeighbors, 2);
  EXPECT_EQ(thinned->neighbors_used, 10);
  // The thinned surface still covers every query, and is followed closely.
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    ASSERT_EQ(thinned->covered[static_cast<size_t>(i)], 1) << i;
    EXPECT_NEAR(thinned->points.row(i).norm(), 1, 1e-3);
  }
}

TEST(MlsTest, GivenQuerySpacingReplacesTheMeasuredOne) {
  const KdTree surface = Tree(Sphere(8000));
  const Eigen::MatrixX3d queries = NearSphere(4000, 0.005, 5);
  auto measured = ProjectOntoSurface(queries, surface, {});
  MlsOptions given;
  given.query_spacing = MedianSpacing(Tree(queries));
  auto same = ProjectOntoSurface(queries, surface, given);
  ASSERT_TRUE(measured.ok() && same.ok());
  EXPECT_EQ(same->points, measured->points);
  EXPECT_EQ(same->covered, measured->covered);
  EXPECT_EQ(same->neighbors_used, measured->neighbors_used);
  EXPECT_EQ(same->coverage_radius, measured->coverage_radius);
  // It is used: three times the spacing asks for the most neighbours.
  given.query_spacing *= 3;
  auto wider = ProjectOntoSurface(queries, surface, given);
  ASSERT_TRUE(wider.ok());
  EXPECT_EQ(wider->neighbors_used, 40);
  EXPECT_GT(wider->coverage_radius, measured->coverage_radius);
  given.query_spacing = -1;
  EXPECT_EQ(ProjectOntoSurface(queries, surface, given).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(MlsTest, DeterministicWhateverTheThreads) {
  const KdTree surface = Tree(Sphere(10000));
  const Eigen::MatrixX3d queries = NearSphere(3000, 0.01, 4);
  MlsOptions one;
  one.threads = 1;
  MlsOptions three;
  three.threads = 3;
  auto a = ProjectOntoSurface(queries, surface, one);
  auto b = ProjectOntoSurface(queries, surface, three);
  auto c = ProjectOntoSurface(queries, surface, three);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->points, b->points);
  EXPECT_EQ(b->points, c->points);
  EXPECT_EQ(a->covered, b->covered);
}

TEST(MlsTest, RejectsBadInputAndHonoursCancellation) {
  const KdTree surface = Tree(Sphere(1000));
  const Eigen::MatrixX3d queries = Sphere(100);
  MlsOptions bad;
  bad.polynomial_degree = 3;
  EXPECT_EQ(ProjectOntoSurface(queries, surface, bad).status().code(),
            StatusCode::kInvalidArgument);
  bad = {};
  bad.neighbors = 2;
  EXPECT_EQ(ProjectOntoSurface(queries, surface, bad).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(ProjectOntoSurface(Eigen::MatrixX3d(0, 3), surface, {}).status().code(),
            StatusCode::kInvalidArgument);
  Eigen::MatrixX3d nan_query = queries;
  nan_query(7, 0) = std::nan("");
  auto r = ProjectOntoSurface(nan_query, surface, {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("query 7"), std::string::npos) << r.status().message();
  Progress stop;
  stop.cancelled = [] { return true; };
  EXPECT_EQ(ProjectOntoSurface(queries, surface, {}, stop).status().code(), StatusCode::kCancelled);
}

TEST(InterpolateAttributesTest, ExactHitsConstantsAndBounds) {
  const Eigen::MatrixX3d points = Sphere(3000);
  const KdTree surface = Tree(points);
  // Attribute = position: a smooth field.
  const Eigen::MatrixX3d attributes = points * 100;
  const Eigen::MatrixX3d hits = InterpolateAttributes(points.topRows(50), surface, attributes, 6);
  EXPECT_EQ(hits, attributes.topRows(50));
  const Eigen::MatrixX3d queries = NearSphere(500, 0.01, 5);
  const Eigen::MatrixX3d constant = Eigen::MatrixX3d::Constant(points.rows(), 3, 42.0);
  const Eigen::MatrixX3d flat = InterpolateAttributes(queries, surface, constant, 6);
  EXPECT_LT((flat.array() - 42.0).abs().maxCoeff(), 1e-12);
  // Each result is a convex combination of its 6 nearest attributes.
  const Eigen::MatrixX3d mixed = InterpolateAttributes(queries, surface, attributes, 6);
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const auto neighbors = surface.Knn(queries.row(i).transpose(), 6);
    for (int c = 0; c < 3; ++c) {
      double lo = 1e300, hi = -1e300;
      for (const Neighbor& n : neighbors) {
        lo = std::min(lo, attributes(n.index, c));
        hi = std::max(hi, attributes(n.index, c));
      }
      EXPECT_GE(mixed(i, c), lo - 1e-9);
      EXPECT_LE(mixed(i, c), hi + 1e-9);
    }
  }
}

}  // namespace
}  // namespace pointmark
