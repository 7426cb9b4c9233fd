#include "core/spectral/ldlt_solver.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>
#include <vector>

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// A random graph Laplacian (each vertex linked to a few random others) plus
// `shift` on the diagonal: SPD for shift > 0, indefinite for shift < 0.
SparseMatrix ShiftedRandomLaplacian(int n, double shift, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::uniform_real_distribution<double> weight(0.5, 2.0);
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < n; ++i) {
    for (int e = 0; e < 3; ++e) {
      const int j = pick(rng);
      if (j == i) continue;
      const double w = weight(rng);
      t.emplace_back(i, j, -w);
      t.emplace_back(j, i, -w);
      t.emplace_back(i, i, w);
      t.emplace_back(j, j, w);
    }
    t.emplace_back(i, i, shift);
  }
  SparseMatrix m(n, n);
  m.setFromTriplets(t.begin(), t.end());
  return m;
}

TEST(LdltSolverTest, MatchesDenseCholeskyOracle) {
  for (int n : {1, 2, 7, 300}) {
    const SparseMatrix a = ShiftedRandomLaplacian(n, 0.01, 10 + n);
    auto solver = LdltSolver::Create(a);
    ASSERT_TRUE(solver.ok()) << solver.status().ToString();
    ASSERT_EQ(solver->size(), n);
    const Eigen::MatrixXd dense(a);
    const Eigen::LLT<Eigen::MatrixXd> oracle(dense);
    std::mt19937 rng(n);
    std::normal_distribution<double> normal;
    for (int trial = 0; trial < 3; ++trial) {
      Eigen::VectorXd b(n), x(n);
      for (int i = 0; i < n; ++i) b[i] = normal(rng);
      solver->Solve(b, x);
      const Eigen::VectorXd expected = oracle.solve(b);
      EXPECT_LE((x - expected).norm(), 1e-9 * expected.norm()) << "n = " << n;
      EXPECT_LE((dense * x - b).norm(), 1e-9 * b.norm()) << "n = " << n;
    }
  }
}

TEST(LdltSolverTest, SolvesInPlace) {
  const SparseMatrix a = ShiftedRandomLaplacian(50, 0.1, 3);
  auto solver = LdltSolver::Create(a);
  ASSERT_TRUE(solver.ok());
  Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(50, -1, 1), separate(50);
  solver->Solve(b, separate);
  solver->Solve(b, b);
  EXPECT_EQ(b, separate);
}

TEST(LdltSolverTest, RejectsMatrixThatIsNotPositiveDefinite) {
  // A Laplacian shifted down has one negative eigenvalue per component.
  auto solver = LdltSolver::Create(ShiftedRandomLaplacian(40, -0.01, 4));
  ASSERT_FALSE(solver.ok());
  EXPECT_EQ(solver.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(solver.status().message().find("not positive definite"), std::string::npos);
}

}  // namespace
}  // namespace pointmark
