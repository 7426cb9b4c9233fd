// Per-point surface normals by principal component analysis of each point's
// k nearest neighbours (the eigenvector of the smallest covariance eigenvalue).
//
// Orientation rule. A PCA normal has no sign. FPFH (core/extract/fpfh.h) needs
// the two clouds' signs to agree, and no cheap rule guarantees that under
// rotation, scale and cropping together: "away from the centroid" flips for
// points whose centroid direction changes with the crop, a viewpoint does not
// exist for a leaked copy, and propagation over a minimum spanning tree
// (Hoppe et al. 1992) depends on where it starts and on holes. So the
// descriptor is made sign-invariant instead (see fpfh.h) and the sign here is
// only a deterministic convention: the component of largest magnitude is
// non-negative (ties: the first such axis). It is NOT rotation-invariant and
// nothing should rely on it across clouds.
//
// Units: normals are unit vectors; `k` counts points, so the estimate is
// invariant under similarity transforms up to ties in the neighbour order.
// Complexity: O(n k log n). Thread safety: reentrant; the KdTree is only read.
#pragma once

#include <Eigen/Core>

#include "base/status.h"
#include "core/geometry/kd_tree.h"

namespace pointmark {

// The normal at every point of `tree` (row i is the normal of tree point i)
// from its `k` nearest points (the point itself included). Fails with
// kInvalidArgument when k < 3 or the tree has fewer than 3 points. A point
// whose neighbours coincide gets the normal (0, 0, 1).
Result<Eigen::MatrixX3d> EstimateNormals(const KdTree& tree, int k);

// The normal of the neighbourhood `neighbors` of tree points (PCA, same sign
// rule as above); (0, 0, 1) when they coincide.
Eigen::Vector3d PcaNormal(const KdTree& tree, const std::vector<Neighbor>& neighbors);

}  // namespace pointmark
