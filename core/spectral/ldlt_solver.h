// Repeated solves with a sparse symmetric positive definite matrix: the
// operator (B - sigma I)^-1 of shift-invert Lanczos (core/shift_invert_lanczos.h),
// applied once per Lanczos step. Internal.
//
// Eigen's SimplicialLDLT (AMD ordering) computes P A P^T = L D L^T once; the
// solve is our own loop over the same factor because Eigen's backward
// substitution is one long chain of dependent multiply-adds per row; four
// independent partial sums take about a third less time per solve
// (docs/performance.md, "Eigen solver").
//
// Thread safety: Solve is const and may be called concurrently.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "base/status.h"

namespace pointmark {

class LdltSolver {
 public:
  // Factors the symmetric matrix `a` (only its lower triangle is read). Fails
  // with kInvalidArgument when a is not positive definite (a pivot <= 0, which
  // by Sylvester's law of inertia is exactly when an eigenvalue is <= 0).
  static Result<LdltSolver> Create(const Eigen::SparseMatrix<double>& a);

  // x = A^-1 b. `b` and `x` have size() entries; they may alias.
  void Solve(Eigen::Ref<const Eigen::VectorXd> b, Eigen::Ref<Eigen::VectorXd> x) const;

  Eigen::Index size() const { return static_cast<Eigen::Index>(permutation_.size()); }

 private:
  LdltSolver() = default;

  std::vector<int> permutation_;   // (P b)[permutation_[i]] = b[i]
  std::vector<int> column_start_;  // strictly lower part of L, compressed by column
  std::vector<int> row_;
  std::vector<double> value_;
  Eigen::VectorXd inverse_pivot_;  // 1 / D
};

}  // namespace pointmark
