// The typical distance between neighbouring points of a set: the unit in
// which registration and MLS express their tolerances and supports, so that
// they work whatever the cloud's units and density.
#pragma once

#include <Eigen/Core>

#include "core/geometry/kd_tree.h"

namespace pointmark {

// Median distance from a point of `tree` to its nearest other point, over at
// most `max_samples` points taken at an even stride through the rows
// (deterministic). 0 for a single point or when most points are duplicates.
double MedianSpacing(const KdTree& tree, Eigen::Index max_samples = 2000);

}  // namespace pointmark
