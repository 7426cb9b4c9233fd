#include "core/attacks/attack_internal.h"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <numbers>

namespace pointmark::attack_internal {

uint64_t Random::Below(uint64_t n) {
  // Accept only draws below the largest multiple of n, so every residue is
  // equally likely.
  const uint64_t limit =
      std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % n;
  uint64_t x;
  do {
    x = engine_();
  } while (x >= limit);
  return x % n;
}

Eigen::Vector3d Random::UnitVector() {
  while (true) {
    const Eigen::Vector3d v(Signed(), Signed(), Signed());
    const double n2 = v.squaredNorm();
    if (n2 > 1e-6 && n2 <= 1.0) return v / std::sqrt(n2);
  }
}

Eigen::Matrix3d Random::Rotation() {
  const double u1 = Uniform(), u2 = Uniform(), u3 = Uniform();
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  const double t2 = 2.0 * std::numbers::pi * u2, t3 = 2.0 * std::numbers::pi * u3;
  const Eigen::Quaterniond q(b * std::cos(t3), a * std::sin(t2), a * std::cos(t2),
                             b * std::sin(t3));
  return q.normalized().toRotationMatrix();
}

void Random::Shuffle(std::vector<int>* values) {
  for (size_t i = values->size(); i > 1; --i) {
    std::swap((*values)[i - 1], (*values)[Below(i)]);
  }
}

uint64_t DeriveSeed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

Status CheckCloud(const PointCloud& cloud) {
  const Eigen::Index n = cloud.positions.rows();
  if (n == 0) return InvalidArgument("the cloud has no points");
  if (cloud.colors.rows() != 0 && cloud.colors.rows() != n) {
    return InvalidArgument("the cloud has " + std::to_string(n) + " points but " +
                           std::to_string(cloud.colors.rows()) +
                           " colors (needs 0 or one per point)");
  }
  if (!cloud.positions.allFinite()) {
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!cloud.positions.row(i).allFinite()) {
        return InvalidArgument("point " + std::to_string(i) + " has a non-finite coordinate");
      }
    }
  }
  return Status::Ok();
}

PointCloud SelectRows(const PointCloud& cloud, const std::vector<int>& indices) {
  PointCloud out;
  const Eigen::Index m = static_cast<Eigen::Index>(indices.size());
  out.positions.resize(m, 3);
  for (Eigen::Index r = 0; r < m; ++r) out.positions.row(r) = cloud.positions.row(indices[r]);
  if (cloud.has_colors()) {
    out.colors.resize(m, 3);
    for (Eigen::Index r = 0; r < m; ++r) out.colors.row(r) = cloud.colors.row(indices[r]);
  }
  return out;
}

Status CheckRange(const char* name, double value, double lo, double hi, bool open_high) {
  const bool ok = value >= lo && (open_high ? value < hi : value <= hi);
  if (ok) return Status::Ok();
  return InvalidArgument(std::string(name) + " must be in [" + FormatNumber(lo) + ", " +
                         FormatNumber(hi) + (open_high ? ")" : "]") + ", got " +
                         FormatNumber(value));
}

}  // namespace pointmark::attack_internal
