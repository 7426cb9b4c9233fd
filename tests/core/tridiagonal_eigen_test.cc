#include "core/spectral/tridiagonal_eigen.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>

#include "core/spectral/blas_lapack.h"

namespace pointmark {
namespace {

Eigen::MatrixXd Dense(const Eigen::VectorXd& diagonal, const Eigen::VectorXd& off) {
  Eigen::MatrixXd t = diagonal.asDiagonal();
  for (Eigen::Index i = 0; i + 1 < diagonal.size(); ++i) t(i, i + 1) = t(i + 1, i) = off[i];
  return t;
}

// Residual, orthonormality and the eigenvalues against a dense oracle.
void ExpectLargestPairs(const Eigen::VectorXd& diagonal, const Eigen::VectorXd& off, int count) {
  auto pairs = LargestTridiagonalEigenpairs(diagonal, off, count);
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  const Eigen::MatrixXd t = Dense(diagonal, off);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> oracle(t);
  const double norm = oracle.eigenvalues().cwiseAbs().maxCoeff();
  ASSERT_EQ(pairs->values.size(), count);
  ASSERT_EQ(pairs->vectors.cols(), count);
  for (int j = 0; j < count; ++j) {
    EXPECT_NEAR(pairs->values[j], oracle.eigenvalues()[diagonal.size() - 1 - j], 1e-12 * norm)
        << "eigenvalue " << j;
  }
  const Eigen::MatrixXd& s = pairs->vectors;
  EXPECT_LE((t * s - s * pairs->values.asDiagonal()).cwiseAbs().maxCoeff(), 1e-12 * norm);
  EXPECT_LE((s.transpose() * s - Eigen::MatrixXd::Identity(count, count)).cwiseAbs().maxCoeff(),
            1e-12);
}

TEST(TridiagonalEigenTest, RandomMatricesAgainstDenseOracle) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int d : {1, 2, 5, 60, 401}) {
    Eigen::VectorXd diagonal(d), off(std::max(0, d - 1));
    for (int i = 0; i < d; ++i) diagonal[i] = u(rng);
    for (int i = 0; i + 1 < d; ++i) off[i] = u(rng);
    for (int count : {1, (d + 1) / 2, d}) ExpectLargestPairs(diagonal, off, count);
  }
}

// Wilkinson's W_21^+ has pairs of eigenvalues that agree to 1e-14 or closer:
// their vectors must still come out orthogonal.
TEST(TridiagonalEigenTest, NearlyRepeatedEigenvaluesOfWilkinsonMatrix) {
  const int d = 21;
  Eigen::VectorXd diagonal(d), off = Eigen::VectorXd::Ones(d - 1);
  for (int i = 0; i < d; ++i) diagonal[i] = std::abs(10 - i);
  ExpectLargestPairs(diagonal, off, 10);
}

// A zero off-diagonal splits T into blocks with identical spectra: exactly
// repeated eigenvalues.
TEST(TridiagonalEigenTest, SplitMatrixWithRepeatedEigenvalues) {
  Eigen::VectorXd diagonal(8), off(7);
  diagonal << 2, 1, 3, 5, 2, 1, 3, 5;
  off << 0.5, 0.25, 1, 0, 0.5, 0.25, 1;
  ExpectLargestPairs(diagonal, off, 6);
}

TEST(TridiagonalEigenTest, RejectsInconsistentArguments) {
  const Eigen::VectorXd diagonal = Eigen::VectorXd::Ones(4), off = Eigen::VectorXd::Zero(3);
  EXPECT_EQ(LargestTridiagonalEigenpairs(diagonal, off, 0).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(LargestTridiagonalEigenpairs(diagonal, off, 5).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(LargestTridiagonalEigenpairs(diagonal, Eigen::VectorXd::Zero(2), 2).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(blas::TridiagonalEigenpairs(diagonal, off, 2, 1).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(BlasTest, GemvAndGemmMatchEigenProducts) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd a(37, 23), b(23, 5);
  for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = u(rng);
  for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = u(rng);
  // A column block has an outer stride larger than its rows.
  const auto block = a.topRows(30);
  Eigen::VectorXd x = b.col(0), y = Eigen::VectorXd::Ones(30);
  blas::Gemv(false, 2.0, block, x, 0.5, y);
  EXPECT_LE((y - (2.0 * block * x + 0.5 * Eigen::VectorXd::Ones(30))).norm(), 1e-12);
  Eigen::VectorXd z = Eigen::VectorXd::Zero(23), w = y;
  blas::Gemv(true, 1.0, block, w, 0.0, z);
  EXPECT_LE((z - block.transpose() * w).norm(), 1e-12);
  Eigen::MatrixXd c(37, 5);
  blas::Gemm(a, b, c);
  EXPECT_LE((c - a * b).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace pointmark
