#include "core/tridiagonal_eigen.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace pointmark {
namespace {

// LU factorization with partial pivoting of T - mu I (Gaussian elimination on
// the band: a row swap adds one super-diagonal), for repeated solves.
class ShiftedTridiagonalLu {
 public:
  ShiftedTridiagonalLu(const Eigen::VectorXd& diagonal, const Eigen::VectorXd& off, double mu,
                       double tiny)
      : n_(diagonal.size()), u0_(n_), u1_(n_), u2_(n_), multiplier_(n_), swapped_(n_) {
    double pivot_row[3] = {diagonal[0] - mu, n_ > 1 ? off[0] : 0.0, 0.0};
    for (Eigen::Index i = 0; i + 1 < n_; ++i) {
      const double below[3] = {off[i], diagonal[i + 1] - mu, i + 2 < n_ ? off[i + 1] : 0.0};
      swapped_[i] = std::abs(below[0]) > std::abs(pivot_row[0]);
      const double* top = swapped_[i] ? below : pivot_row;
      const double* bottom = swapped_[i] ? pivot_row : below;
      const double pivot = Guard(top[0], tiny);
      const double m = bottom[0] / pivot;
      u0_[i] = pivot;
      u1_[i] = top[1];
      u2_[i] = top[2];
      multiplier_[i] = m;
      const double next[3] = {bottom[1] - m * top[1], bottom[2] - m * top[2], 0.0};
      std::copy(next, next + 3, pivot_row);
    }
    u0_[n_ - 1] = Guard(pivot_row[0], tiny);
    u1_[n_ - 1] = u2_[n_ - 1] = 0;
  }

  // x <- (T - mu I)^-1 x
  void Solve(Eigen::Ref<Eigen::VectorXd> x) const {
    for (Eigen::Index i = 0; i + 1 < n_; ++i) {
      if (swapped_[i]) std::swap(x[i], x[i + 1]);
      x[i + 1] -= multiplier_[i] * x[i];
    }
    for (Eigen::Index i = n_ - 1; i >= 0; --i) {
      double s = x[i];
      if (i + 1 < n_) s -= u1_[i] * x[i + 1];
      if (i + 2 < n_) s -= u2_[i] * x[i + 2];
      x[i] = s / u0_[i];
    }
  }

 private:
  // A zero pivot means mu is an eigenvalue to working precision: perturb it by
  // the rounding level, which is what inverse iteration needs anyway.
  static double Guard(double pivot, double tiny) {
    if (std::abs(pivot) >= tiny) return pivot;
    return pivot < 0 ? -tiny : tiny;
  }

  Eigen::Index n_;
  Eigen::VectorXd u0_, u1_, u2_, multiplier_;
  std::vector<bool> swapped_;
};

bool Verify(const Eigen::VectorXd& diagonal, const Eigen::VectorXd& off,
            const TridiagonalPairs& pairs, double norm) {
  const Eigen::Index d = diagonal.size();
  const Eigen::MatrixXd& s = pairs.vectors;
  Eigen::MatrixXd ts = diagonal.asDiagonal() * s;
  if (d > 1) {
    ts.topRows(d - 1) += off.asDiagonal() * s.bottomRows(d - 1);
    ts.bottomRows(d - 1) += off.asDiagonal() * s.topRows(d - 1);
  }
  const double residual = (ts - s * pairs.values.asDiagonal()).cwiseAbs().maxCoeff();
  const Eigen::Index c = s.cols();
  const double orthogonality =
      (s.transpose() * s - Eigen::MatrixXd::Identity(c, c)).cwiseAbs().maxCoeff();
  return residual <= 1e-12 * norm && orthogonality <= 1e-12;
}

}  // namespace

Result<TridiagonalPairs> LargestTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                      const Eigen::VectorXd& off_diagonal,
                                                      int count) {
  const Eigen::Index d = diagonal.size();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> qr;
  qr.computeFromTridiagonal(diagonal, off_diagonal, Eigen::EigenvaluesOnly);
  if (qr.info() != Eigen::Success) {
    return Internal("tridiagonal QR did not converge (size " + std::to_string(d) + ")");
  }
  const double norm =
      std::max(qr.eigenvalues().cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
  TridiagonalPairs out;
  out.values = qr.eigenvalues().tail(count).reverse();
  out.vectors.resize(d, count);

  const double tiny = std::numeric_limits<double>::epsilon() * norm;
  const double cluster_gap = 1e-3 * norm;
  Eigen::Index cluster_start = 0;
  for (int j = 0; j < count; ++j) {
    if (j > 0 && out.values[j - 1] - out.values[j] > cluster_gap) cluster_start = j;
    const ShiftedTridiagonalLu lu(diagonal, off_diagonal, out.values[j], tiny);
    auto x = out.vectors.col(j);
    // Deterministic start with components along every eigenvector in general.
    for (Eigen::Index i = 0; i < d; ++i) x[i] = 1.0 + 0.5 * std::sin(1.0 + 7.0 * i + 3.0 * j);
    for (int iteration = 0; iteration < 3; ++iteration) {
      lu.Solve(x);
      x.normalize();
      for (Eigen::Index k = cluster_start; k < j; ++k)
        x -= out.vectors.col(k).dot(x) * out.vectors.col(k);
      x.normalize();
    }
  }
  if (Verify(diagonal, off_diagonal, out, norm)) return out;

  qr.computeFromTridiagonal(diagonal, off_diagonal, Eigen::ComputeEigenvectors);
  if (qr.info() != Eigen::Success) {
    return Internal("tridiagonal QR did not converge (size " + std::to_string(d) + ")");
  }
  out.values = qr.eigenvalues().tail(count).reverse();
  out.vectors = qr.eigenvectors().rightCols(count).rowwise().reverse();
  return out;
}

}  // namespace pointmark
