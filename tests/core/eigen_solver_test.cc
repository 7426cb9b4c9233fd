#include "core/spectral/eigen_solver.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "core/geometry/knn_graph.h"
#include "core/io/cloud_io.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

using testing::NearestPatch;

Eigen::MatrixX3d SurfacePatch(int n, unsigned seed) { return testing::HeightFieldPatch(n, seed); }

Eigen::MatrixX3d ReadBunny() {
  Result<CloudFile> file = ReadCloudFile(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  EXPECT_TRUE(file.ok()) << file.status().ToString();
  return file.ok() ? file->cloud().positions : Eigen::MatrixX3d();
}

SparseMatrix Laplacian(const Eigen::MatrixX3d& p, int k = 8) {
  auto l = BuildKnnLaplacian(p, k);
  EXPECT_TRUE(l.ok()) << l.status().ToString();
  return l.ok() ? *l : SparseMatrix();
}

// The properties every result must have, checked against the input matrix.
void ExpectValidPairs(const SparseMatrix& l, int count, const EigenPairs& pairs, double residual) {
  ASSERT_EQ(pairs.values.size(), count);
  ASSERT_EQ(pairs.vectors.rows(), l.rows());
  ASSERT_EQ(pairs.vectors.cols(), count);
  for (int j = 1; j < count; ++j) EXPECT_LE(pairs.values[j - 1], pairs.values[j]) << j;
  const Eigen::MatrixXd r = l * pairs.vectors - pairs.vectors * pairs.values.asDiagonal();
  const double measured = r.colwise().norm().maxCoeff();
  EXPECT_LE(measured, residual);
  EXPECT_NEAR(pairs.max_residual, measured, 1e-12);
  const Eigen::MatrixXd gram = pairs.vectors.transpose() * pairs.vectors;
  EXPECT_LE((gram - Eigen::MatrixXd::Identity(count, count)).cwiseAbs().maxCoeff(), 1e-10);
  for (int j = 0; j < count; ++j) {
    Eigen::Index where = 0;
    const double biggest = pairs.vectors.col(j).cwiseAbs().maxCoeff(&where);
    EXPECT_GT(pairs.vectors(where, j), 0) << "column " << j << " not sign-canonical";
    EXPECT_GT(biggest, 0);
  }
}

// Dense oracle: all eigenpairs, increasing.
Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> Oracle(const SparseMatrix& l) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(l));
}

EigenSolverOptions ForceLanczos() {
  EigenSolverOptions options;
  options.dense_below = 0;
  return options;
}

EigenSolverOptions ForceDense() {
  EigenSolverOptions options;
  options.dense_below = std::numeric_limits<int>::max();
  return options;
}

TEST(EigenSolverTest, MatchesDenseOracleOnSmallGraph) {
  const SparseMatrix l = Laplacian(SurfacePatch(300, 21));
  ASSERT_EQ(CountConnectedComponents(l), 1);
  const auto oracle = Oracle(l);
  const int count = 60;
  for (const EigenSolverOptions& options : {ForceLanczos(), ForceDense()}) {
    auto pairs = SmallestEigenpairs(l, count, options);
    ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
    ExpectValidPairs(l, count, *pairs, 1e-8);
    for (int j = 0; j < count; ++j) {
      EXPECT_NEAR(pairs->values[j], oracle.eigenvalues()[j], 1e-9) << j;
      // Eigenvectors are defined up to sign; compare where the eigenvalue is isolated.
      const double gap =
          std::min(j > 0 ? oracle.eigenvalues()[j] - oracle.eigenvalues()[j - 1] : 1.0,
                   oracle.eigenvalues()[j + 1] - oracle.eigenvalues()[j]);
      if (gap < 1e-4) continue;
      Eigen::VectorXd expected = oracle.eigenvectors().col(j);
      Eigen::Index where = 0;
      expected.cwiseAbs().maxCoeff(&where);
      if (expected[where] < 0) expected = -expected;
      EXPECT_LE((pairs->vectors.col(j) - expected).cwiseAbs().maxCoeff(), 1e-6) << j;
    }
  }
  // The shift-invert path really ran (dense path reports 0 iterations).
  EXPECT_GT(SmallestEigenpairs(l, count, ForceLanczos())->iterations, count);
  EXPECT_EQ(SmallestEigenpairs(l, count, ForceDense())->iterations, 0);
}

TEST(EigenSolverTest, ReturnsOneZeroEigenvaluePerComponent) {
  // Three patches of different sizes, far apart, interleaved in the point order.
  const Eigen::MatrixX3d a = SurfacePatch(120, 1), b = SurfacePatch(100, 2),
                         c = SurfacePatch(80, 3);
  Eigen::MatrixX3d p(300, 3);
  std::vector<int> component(300);
  int ia = 0, ib = 0, ic = 0;
  for (int i = 0; i < 300; ++i) {
    if ((i % 3 == 0 && ia < 120) || (ib >= 100 && ic >= 80)) {
      p.row(i) = a.row(ia++);
      component[i] = 0;
    } else if ((i % 3 == 1 && ib < 100) || ic >= 80) {
      p.row(i) = b.row(ib++) + Eigen::RowVector3d(10, 0, 0);
      component[i] = 1;
    } else {
      p.row(i) = c.row(ic++) + Eigen::RowVector3d(0, 10, 0);
      component[i] = 2;
    }
  }
  const SparseMatrix l = Laplacian(p);
  ASSERT_EQ(CountConnectedComponents(l), 3);
  const auto oracle = Oracle(l);
  const int count = 40;
  auto pairs = SmallestEigenpairs(l, count, ForceLanczos());
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ExpectValidPairs(l, count, *pairs, 1e-8);
  for (int j = 0; j < count; ++j) EXPECT_NEAR(pairs->values[j], oracle.eigenvalues()[j], 1e-9) << j;
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(pairs->values[j], 0.0, 1e-10);
  EXPECT_GT(pairs->values[3], 1e-3);
  // Each null vector is constant on one component and zero elsewhere.
  for (int j = 0; j < 3; ++j) {
    int support = -1;
    for (int i = 0; i < 300; ++i) {
      const double v = pairs->vectors(i, j);
      if (std::abs(v) < 1e-9) continue;
      if (support < 0) support = component[i];
      EXPECT_EQ(component[i], support);
    }
    ASSERT_GE(support, 0);
    const double size = support == 0 ? 120 : support == 1 ? 100 : 80;
    for (int i = 0; i < 300; ++i) {
      if (component[i] == support) {
        EXPECT_NEAR(pairs->vectors(i, j), 1 / std::sqrt(size), 1e-9);
      }
    }
  }
}

TEST(EigenSolverTest, FindsRepeatedEigenvaluesOfIdenticalComponents) {
  // Two translated copies of one patch: every eigenvalue appears twice.
  const Eigen::MatrixX3d a = SurfacePatch(150, 8);
  Eigen::MatrixX3d p(300, 3);
  p << a, a.rowwise() + Eigen::RowVector3d(0, 0, 5);
  const SparseMatrix l = Laplacian(p);
  ASSERT_EQ(CountConnectedComponents(l), 2);
  const auto oracle = Oracle(l);
  const int count = 31;
  auto pairs = SmallestEigenpairs(l, count, ForceLanczos());
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ExpectValidPairs(l, count, *pairs, 1e-8);
  for (int j = 0; j < count; ++j) EXPECT_NEAR(pairs->values[j], oracle.eigenvalues()[j], 1e-9) << j;
  for (int j = 0; j + 1 < count; j += 2) EXPECT_NEAR(pairs->values[j], pairs->values[j + 1], 1e-9);
}

TEST(EigenSolverTest, FindsRepeatedEigenvaluesInOneComponent) {
  // Cycle graph: eigenvalues 2 - 2 cos(2 pi j / n), each j != 0 twice.
  const int n = 400;
  const SparseMatrix l = testing::CycleLaplacian(n);
  const int count = 21;
  auto pairs = SmallestEigenpairs(l, count, ForceLanczos());
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ExpectValidPairs(l, count, *pairs, 1e-8);
  for (int j = 0; j < count; ++j) {
    const double expected = 2 - 2 * std::cos(2 * M_PI * ((j + 1) / 2) / n);
    EXPECT_NEAR(pairs->values[j], expected, 1e-12) << j;
  }
}

TEST(EigenSolverTest, BunnyPatchResidualAndOrthonormality) {
  const Eigen::MatrixX3d bunny = ReadBunny();
  ASSERT_EQ(bunny.rows(), 34835);
  const SparseMatrix l = Laplacian(NearestPatch(bunny, 1234, 2000));
  const int count = 200;
  auto pairs = SmallestEigenpairs(l, count);
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ExpectValidPairs(l, count, *pairs, 1e-8);
  // One zero eigenvalue per component, then positive ones.
  const int components = CountConnectedComponents(l);
  for (int j = 0; j < components; ++j) EXPECT_NEAR(pairs->values[j], 0.0, 1e-10);
  EXPECT_GT(pairs->values[components], 1e-6);
  EXPECT_GT(pairs->iterations, 0);
}

TEST(EigenSolverTest, LargerSurfacePatchAndDeterminism) {
  const SparseMatrix l = Laplacian(SurfacePatch(2000, 5));
  const int count = 200;
  auto first = SmallestEigenpairs(l, count);
  auto second = SmallestEigenpairs(l, count);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  ASSERT_TRUE(second.ok());
  ExpectValidPairs(l, count, *first, 1e-8);
  EXPECT_TRUE(first->values == second->values);
  EXPECT_TRUE(first->vectors == second->vectors);
  EXPECT_EQ(first->iterations, second->iterations);
  EXPECT_NEAR(first->values[0], 0.0, 1e-10);

  // No eigenvalue skipped: by Sylvester's law of inertia, L - tau I has exactly
  // as many negative LDL^T pivots as L has eigenvalues below tau.
  auto more = SmallestEigenpairs(l, count + 1);
  ASSERT_TRUE(more.ok());
  const double tau = 0.5 * (more->values[count - 1] + more->values[count]);
  ASSERT_GT(more->values[count] - more->values[count - 1], 1e-6);
  SparseMatrix shifted = l;
  for (int i = 0; i < l.rows(); ++i) shifted.coeffRef(i, i) -= tau;
  Eigen::SimplicialLDLT<SparseMatrix, Eigen::Lower, Eigen::AMDOrdering<int>> ldlt(shifted);
  ASSERT_EQ(ldlt.info(), Eigen::Success);
  EXPECT_EQ((ldlt.vectorD().array() < 0).count(), count);
}

TEST(EigenSolverTest, SubspaceOptionGivesSamePairs) {
  const SparseMatrix l = Laplacian(SurfacePatch(800, 6));
  const int count = 80;
  auto automatic = SmallestEigenpairs(l, count);
  EigenSolverOptions small;
  small.subspace = count + 1;  // converges only after many extensions
  auto extended = SmallestEigenpairs(l, count, small);
  ASSERT_TRUE(automatic.ok()) << automatic.status().ToString();
  ASSERT_TRUE(extended.ok()) << extended.status().ToString();
  ExpectValidPairs(l, count, *extended, 1e-8);
  EXPECT_LE((automatic->values - extended->values).cwiseAbs().maxCoeff(), 1e-10);
  for (const double shift : {-1e-3, -1e-1}) {
    EigenSolverOptions shifted;
    shifted.shift = shift;
    auto other = SmallestEigenpairs(l, count, shifted);
    ASSERT_TRUE(other.ok()) << other.status().ToString();
    EXPECT_LE((automatic->values - other->values).cwiseAbs().maxCoeff(), 1e-10);
  }
}

TEST(EigenSolverTest, ReportsNonConvergence) {
  const SparseMatrix l = Laplacian(SurfacePatch(600, 7));
  EigenSolverOptions options;
  options.subspace = 51;
  options.max_iterations = 1;
  auto pairs = SmallestEigenpairs(l, 50, options);
  ASSERT_FALSE(pairs.ok());
  EXPECT_EQ(pairs.status().code(), StatusCode::kInternal);
  const std::string message = pairs.status().message();
  EXPECT_NE(message.find("50 eigenpairs"), std::string::npos) << message;
  EXPECT_NE(message.find("600"), std::string::npos) << message;
  EXPECT_NE(message.find("1 iterations"), std::string::npos) << message;
}

TEST(EigenSolverTest, RejectsBadArguments) {
  const SparseMatrix l = Laplacian(SurfacePatch(100, 4));
  auto expect_invalid = [](const Result<EigenPairs>& r, const std::string& needle) {
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  };
  expect_invalid(SmallestEigenpairs(l, 0), "count = 0");
  expect_invalid(SmallestEigenpairs(l, 100), "size = 100");
  EXPECT_TRUE(SmallestEigenpairs(l, 99).ok());

  EigenSolverOptions zero_shift;
  zero_shift.shift = 0;
  expect_invalid(SmallestEigenpairs(l, 10, zero_shift), "shift");
  EigenSolverOptions bad_tolerance;
  bad_tolerance.tolerance = 0;
  expect_invalid(SmallestEigenpairs(l, 10, bad_tolerance), "tolerance");
  EigenSolverOptions bad_subspace;
  bad_subspace.subspace = 10;
  expect_invalid(SmallestEigenpairs(l, 10, bad_subspace), "subspace = 10");
  EigenSolverOptions bad_iterations;
  bad_iterations.max_iterations = 0;
  expect_invalid(SmallestEigenpairs(l, 10, bad_iterations), "max_iterations");

  expect_invalid(SmallestEigenpairs(SparseMatrix(5, 4), 1), "5 x 4");
  SparseMatrix asymmetric = l;
  asymmetric.coeffRef(3, 7) += 0.5;
  expect_invalid(SmallestEigenpairs(asymmetric, 10), "symmetric");
  SparseMatrix non_finite = l;
  non_finite.coeffRef(2, 2) = std::numeric_limits<double>::infinity();
  expect_invalid(SmallestEigenpairs(non_finite, 10), "not finite");
  // -L has negative eigenvalues: not PSD, on both the dense and the Lanczos path.
  const SparseMatrix negative = -l;
  expect_invalid(SmallestEigenpairs(negative, 10, ForceDense()), "positive semi-definite");
  expect_invalid(SmallestEigenpairs(negative, 10, ForceLanczos()), "positive semi-definite");
}

}  // namespace
}  // namespace pointmark
