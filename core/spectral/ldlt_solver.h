// Repeated solves with a sparse symmetric matrix: the operator
// (B - sigma I)^-1 of shift-invert Lanczos (core/shift_invert_lanczos.h),
// applied once per Lanczos step. Internal.
//
// Eigen's SimplicialLDLT (AMD ordering) computes P A P^T = L D L^T once; the
// solve is our own loop over the same factor because Eigen's substitutions
// are long chains of dependent multiply-adds; both of ours are sparse dot
// products with four independent partial sums, which take about 40 % less
// time per solve (docs/performance.md, "Eigen solver").
//
// Thread safety: LdltSolver::Solve is const and may be called concurrently.
// ShiftedFactorizations is not: one per thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "base/status.h"

namespace pointmark {

// ||m||_1: the largest absolute column sum.
double ColumnSumNorm(const Eigen::SparseMatrix<double>& m);

class LdltSolver {
 public:
  // Factors the symmetric matrix `a` (only its lower triangle is read). Fails
  // with kInvalidArgument when a is not positive definite (a pivot <= 0, which
  // by Sylvester's law of inertia is exactly when an eigenvalue is <= 0).
  static Result<LdltSolver> Create(const Eigen::SparseMatrix<double>& a);

  // x = A^-1 b. `b` and `x` have size() entries; they may alias.
  void Solve(Eigen::Ref<const Eigen::VectorXd> b, Eigen::Ref<Eigen::VectorXd> x) const;

  Eigen::Index size() const { return static_cast<Eigen::Index>(permutation_.size()); }

  // Pivots of D below zero: by Sylvester's law of inertia, the number of
  // eigenvalues of A below zero.
  int negative_pivots() const { return negative_pivots_; }

 private:
  friend class ShiftedFactorizations;
  LdltSolver() = default;
  template <typename Factor>
  static LdltSolver FromFactor(const Factor& factor, Eigen::Index n);

  // The strictly lower part of L, compressed: entries start[k] .. start[k + 1]
  // of row (by_row_) or column (by_column_) k.
  struct Strict {
    std::vector<int> start, index;
    std::vector<double> value;
  };
  static void Compress(const Eigen::SparseMatrix<double>& m, bool keep_below, Strict* out);

  std::vector<int> permutation_;  // (P b)[permutation_[i]] = b[i]
  Strict by_row_, by_column_;
  Eigen::VectorXd inverse_pivot_;  // 1 / D
  int negative_pivots_ = 0;
};

// LDL^T factorizations of B - sigma I for several shifts of one symmetric
// matrix B (spectrum slicing, core/spectrum_slicing.h), sharing one AMD
// ordering and symbolic analysis. B - sigma I may be indefinite: there is no
// pivoting, so a shift that makes a pivot (nearly) zero is refused and the
// caller moves it.
class ShiftedFactorizations {
 public:
  // Keeps a copy of B. Every diagonal entry of B is stored (inserted when absent).
  explicit ShiftedFactorizations(const Eigen::SparseMatrix<double>& b);
  ShiftedFactorizations(ShiftedFactorizations&&) noexcept;
  ~ShiftedFactorizations();

  // The solver of B - sigma I. kFailedPrecondition when a pivot has
  // |d| <= 1e-13 ||B||_1 (sigma is too close to an eigenvalue of a leading
  // block for a factorization without pivoting).
  Result<LdltSolver> Factor(double sigma);
  // The number of eigenvalues of B below sigma (negative pivots of the
  // factorization above); same failure.
  Result<int> CountBelow(double sigma);

 private:
  Status Refactor(double sigma);

  struct Impl;
  std::unique_ptr<Impl> impl_;
  Eigen::SparseMatrix<double> shifted_;
  std::vector<int> diagonal_;  // index into shifted_'s values of each diagonal entry
  Eigen::VectorXd base_diagonal_;
  double norm_ = 0;
};

}  // namespace pointmark
