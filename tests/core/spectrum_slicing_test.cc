#include "core/spectral/spectrum_slicing.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <string>
#include <vector>

#include "core/geometry/knn_graph.h"
#include "core/io/cloud_io.h"
#include "core/spectral/ldlt_solver.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

SparseMatrix SurfaceLaplacian(int n, unsigned seed) {
  auto l = BuildKnnLaplacian(testing::HeightFieldPatch(n, seed), 8);
  EXPECT_TRUE(l.ok()) << l.status().ToString();
  return l.ok() ? *l : SparseMatrix();
}

Eigen::VectorXd OracleValues(const SparseMatrix& m) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Eigen::MatrixXd(m), Eigen::EigenvaluesOnly)
      .eigenvalues();
}

double OrthonormalityError(const Eigen::MatrixXd& v) {
  return (v.transpose() * v - Eigen::MatrixXd::Identity(v.cols(), v.cols())).cwiseAbs().maxCoeff();
}

TEST(ShiftedFactorizationsTest, CountBelowIsTheInertiaOfTheOracle) {
  const SparseMatrix l = SurfaceLaplacian(400, 3);
  const Eigen::VectorXd oracle = OracleValues(l);
  ShiftedFactorizations shifts(l);
  for (int k : {1, 17, 80, 200, 399}) {
    // Midway between eigenvalues k - 1 and k: exactly k lie below.
    const double sigma = 0.5 * (oracle[k - 1] + oracle[k]);
    auto below = shifts.CountBelow(sigma);
    ASSERT_TRUE(below.ok()) << below.status().ToString();
    EXPECT_EQ(*below, k) << "sigma " << sigma;
  }
  auto none = shifts.CountBelow(-0.5);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(*none, 0);
}

TEST(ShiftedFactorizationsTest, SolvesIndefiniteShiftedSystems) {
  const SparseMatrix l = SurfaceLaplacian(300, 4);
  const Eigen::VectorXd oracle = OracleValues(l);
  ShiftedFactorizations shifts(l);
  const double sigma = 0.5 * (oracle[40] + oracle[41]);
  auto solver = shifts.Factor(sigma);
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  EXPECT_EQ(solver->negative_pivots(), 41);
  Eigen::MatrixXd dense = Eigen::MatrixXd(l);
  dense.diagonal().array() -= sigma;
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(300, -1, 2);
  Eigen::VectorXd x(300);
  solver->Solve(b, x);
  EXPECT_LE((dense * x - b).norm(), 1e-9 * b.norm() * x.norm());
}

TEST(ShiftedFactorizationsTest, RefusesAShiftThatZeroesAPivot) {
  // Diagonal: the pivots are the entries minus sigma.
  SparseMatrix d(3, 3);
  d.insert(0, 0) = 1;
  d.insert(1, 1) = 2;
  d.insert(2, 2) = 3;
  ShiftedFactorizations shifts(d);
  auto at = shifts.CountBelow(2);
  ASSERT_FALSE(at.ok());
  EXPECT_EQ(at.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(at.status().message().find("move the shift"), std::string::npos)
      << at.status().message();
  auto near = shifts.CountBelow(2.5);
  ASSERT_TRUE(near.ok());
  EXPECT_EQ(*near, 2);
}

TEST(SlicedLanczosTest, MatchesTheDenseOracleWithACertificate) {
  const SparseMatrix l = SurfaceLaplacian(900, 5);
  const Eigen::VectorXd oracle = OracleValues(l);
  const int count = 150;
  const double norm = ColumnSumNorm(l);
  for (int slices : {2, 3, 4}) {
    auto sliced = SlicedLanczos(l, count, LanczosSettings{}, slices);
    ASSERT_TRUE(sliced.ok()) << sliced.status().ToString();
    EXPECT_EQ(sliced->slices, slices);
    EXPECT_EQ(sliced->certified_count, count);
    const LanczosPairs& p = sliced->pairs;
    ASSERT_EQ(p.values.size(), count);
    EXPECT_LE((p.values - oracle.head(count)).cwiseAbs().maxCoeff(), 1e-9) << slices;
    EXPECT_LE(p.max_residual, 1e-10 * norm);
    const Eigen::MatrixXd r = l * p.vectors - p.vectors * p.values.asDiagonal();
    EXPECT_LE(r.colwise().norm().maxCoeff(), 1e-10 * norm);
    // Vectors of different slices come from different runs: still orthonormal.
    EXPECT_LE(OrthonormalityError(p.vectors), 1e-9) << slices;
  }
}

TEST(SlicedLanczosTest, SlicedAndPlainRunsAgreeOnTheEmbedsPatch) {
  // The pipeline's patch size and m (2,180 points, m = 218) on the bunny.
  Result<CloudFile> file = ReadCloudFile(testing::FixturePath("bunny.ply"));
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  auto full = BuildKnnLaplacian(testing::NearestPatch(file->cloud().positions, 20000, 2180), 8);
  ASSERT_TRUE(full.ok());
  ASSERT_EQ(CountConnectedComponents(*full), 1);
  const int count = 218;
  auto plain = SlicedLanczos(*full, count, LanczosSettings{}, 1);
  auto sliced = SlicedLanczos(*full, count, LanczosSettings{}, 3);
  ASSERT_TRUE(plain.ok() && sliced.ok());
  EXPECT_EQ(plain->slices, 1);
  EXPECT_EQ(plain->certified_count, -1);
  EXPECT_EQ(sliced->slices, 3);
  EXPECT_EQ(sliced->certified_count, count);
  const Eigen::VectorXd& a = plain->pairs.values;
  const Eigen::VectorXd& b = sliced->pairs.values;
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-10);
  // Same eigenvectors up to sign where the eigenvalue is isolated.
  int compared = 0;
  for (int j = 0; j < count; ++j) {
    const double gap =
        std::min(j > 0 ? a[j] - a[j - 1] : 1.0, j + 1 < count ? a[j + 1] - a[j] : 1.0);
    if (gap < 1e-3) continue;
    EXPECT_GE(std::abs(plain->pairs.vectors.col(j).dot(sliced->pairs.vectors.col(j))), 1 - 1e-9)
        << j;
    ++compared;
  }
  EXPECT_GT(compared, count / 2);
  // Slicing pays in reorthogonalization (steps squared per run), but must
  // not cost many more operator applications in all.
  EXPECT_LE(sliced->pairs.steps, 1.4 * plain->pairs.steps);
}

using testing::CycleLaplacian;

void ExpectCycleSpectrum(const LanczosPairs& pairs, int n, int count) {
  ASSERT_EQ(pairs.values.size(), count);
  for (int j = 0; j < count; ++j) {
    const double expected = 2 - 2 * std::cos(2 * M_PI * ((j + 1) / 2) / n);
    EXPECT_NEAR(pairs.values[j], expected, 1e-12) << j;
  }
}

TEST(SlicedLanczosTest, RepeatedEigenvaluesAreSlicedWithACertificate) {
  // 101 = the zero eigenvalue and 50 pairs: every boundary falls between pairs.
  const int n = 1200, count = 101;
  auto sliced = SlicedLanczos(CycleLaplacian(n), count, LanczosSettings{}, 3);
  ASSERT_TRUE(sliced.ok()) << sliced.status().ToString();
  EXPECT_EQ(sliced->slices, 3);
  EXPECT_EQ(sliced->certified_count, count);
  ExpectCycleSpectrum(sliced->pairs, n, count);
}

TEST(SlicedLanczosTest, ABoundaryBetweenTwoCopiesFallsBackToOnePlainRun) {
  // 150 splits the 75th pair: the last boundary is the repeated eigenvalue
  // itself, where no count can be certified; the block is solved in one run.
  const int n = 1200, count = 150;
  auto sliced = SlicedLanczos(CycleLaplacian(n), count, LanczosSettings{}, 3);
  ASSERT_TRUE(sliced.ok()) << sliced.status().ToString();
  EXPECT_EQ(sliced->slices, 1);
  EXPECT_EQ(sliced->certified_count, -1);
  ExpectCycleSpectrum(sliced->pairs, n, count);
}

TEST(SlicedLanczosTest, SmallCountsUseOneRun) {
  const SparseMatrix l = SurfaceLaplacian(500, 6);
  auto sliced = SlicedLanczos(l, 40, LanczosSettings{}, 4);
  ASSERT_TRUE(sliced.ok());
  EXPECT_EQ(sliced->slices, 1);  // 40 pairs hold one slice of >= 32
  auto two = SlicedLanczos(l, 64, LanczosSettings{}, 4);
  ASSERT_TRUE(two.ok());
  EXPECT_EQ(two->slices, 2);
  EXPECT_EQ(two->certified_count, 64);
}

}  // namespace
}  // namespace pointmark
