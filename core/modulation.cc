#include "core/modulation.h"

#include <algorithm>

namespace pointmark {

Eigen::VectorXd ChipValues(const std::vector<int8_t>& signs, const std::vector<uint8_t>& bits) {
  Eigen::VectorXd b(static_cast<Eigen::Index>(signs.size()));
  for (size_t j = 0; j < signs.size(); ++j) b(j) = signs[j] * (bits[j % bits.size()] ? 1.0 : -1.0);
  return b;
}

// Computed literally, as the paper writes it.
Eigen::MatrixX3d Modulate(const Eigen::MatrixX3d& signal, const Eigen::MatrixXd& v,
                          const Eigen::VectorXd& b, double amplitude) {
  const Eigen::MatrixXd z = v.transpose() * signal;  // m x 3
  const Eigen::MatrixX3d r = signal - v * z;
  Eigen::MatrixXd z_marked = z;
  z_marked.colwise() += amplitude * b;
  return r + v * z_marked;
}

// As with a double copy of V, but converting a few columns at a time: a whole copy is a fresh
// 8am-byte allocation per patch, whose page faults cost more than the
// product. (The bunny's and the parasaurolophus's verify reports came out
// bit-identical to those computed with the whole copy.)
Eigen::VectorXd ProjectOnBasis(const Eigen::MatrixXf& v, const Eigen::VectorXd& x) {
  constexpr Eigen::Index kBlock = 16;
  Eigen::VectorXd out(v.cols());
  Eigen::MatrixXd block(v.rows(), std::min(kBlock, v.cols()));
  for (Eigen::Index j = 0; j < v.cols(); j += kBlock) {
    const Eigen::Index w = std::min(kBlock, v.cols() - j);
    block.leftCols(w) = v.middleCols(j, w).cast<double>();
    out.segment(j, w).noalias() = block.leftCols(w).transpose() * x;
  }
  return out;
}

}  // namespace pointmark
