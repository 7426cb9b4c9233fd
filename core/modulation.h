// Modulation of spectral coefficients (docs/method.md embedding steps 4, 6-9)
// and the projection extraction uses (extraction step 3). Pure functions of
// their arguments; thread-safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace pointmark {

// b_j = p_j (2 M_j - 1) with M_j = W_(j mod w): the chip vector of one
// patch from its signs p (m of them) and the watermark bits W (w).
Eigen::VectorXd ChipValues(const std::vector<int8_t>& signs, const std::vector<uint8_t>& bits);

// Steps 4, 8 and 9 on one signal (a x 3 coordinates or colors) over the basis
// v (a x m): Z = V^T P, R = P - V Z, Z' = Z + amplitude b, returns P' = R + V Z'.
Eigen::MatrixX3d Modulate(const Eigen::MatrixX3d& signal, const Eigen::MatrixXd& v,
                          const Eigen::VectorXd& b, double amplitude);

// V^T x (m values) for a float32 basis V (a x m), in double precision.
Eigen::VectorXd ProjectOnBasis(const Eigen::MatrixXf& v, const Eigen::VectorXd& x);

}  // namespace pointmark
