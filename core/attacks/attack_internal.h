// Shared machinery of the attack implementations (core/attack_*.cc); not part
// of the public API.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "base/status.h"
#include "core/geometry/point_cloud.h"

namespace pointmark::attack_internal {

// Portable random draws: std::mt19937_64's output is fixed by the standard;
// the mappings below are ours, so results do not depend on the library's
// distributions.
class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}

  // Uniform on [0, 1), from the top 53 bits.
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform on [-1, 1).
  double Signed() { return 2.0 * Uniform() - 1.0; }
  // Uniform integer in [0, n), n >= 1, without modulo bias (rejection).
  uint64_t Below(uint64_t n);
  // Uniform on the unit sphere (rejection from the cube).
  Eigen::Vector3d UnitVector();
  // Uniform rotation (Shoemake's unit quaternion from three uniforms).
  Eigen::Matrix3d Rotation();
  // Fisher-Yates shuffle.
  void Shuffle(std::vector<int>* values);

 private:
  std::mt19937_64 engine_;
};

// Independent seeds for the sub-steps of one attack (SplitMix64 finalizer).
uint64_t DeriveSeed(uint64_t seed, uint64_t stream);

// Non-empty, finite positions; colors absent or one row per point.
Status CheckCloud(const PointCloud& cloud);

// The rows `indices` of positions and (if present) colors, in that order.
PointCloud SelectRows(const PointCloud& cloud, const std::vector<int>& indices);

// "name must be in [lo, hi], got v" style message when !(lo <= v <= hi)
// (also rejects NaN); `open_high` makes the upper bound exclusive.
Status CheckRange(const char* name, double value, double lo, double hi, bool open_high = false);

}  // namespace pointmark::attack_internal
