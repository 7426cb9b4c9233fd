// Attacks that move every coordinate in place: uniform noise and quantization.
#include <cmath>
#include <string>

#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"

namespace pointmark {

using attack_internal::CheckCloud;
using attack_internal::CheckRange;

Result<PointCloud> AddUniformNoise(const PointCloud& cloud, const NoiseOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  PM_RETURN_IF_ERROR(CheckRange("intensity", options.intensity, 0.0, 1.0));
  const double amplitude = options.intensity * ComputeBoundingBox(cloud.positions).MaxExtent();
  attack_internal::Random random(options.seed);
  PointCloud out = cloud;
  // Row by row, x then y then z: the draw order is part of the seed contract.
  for (Eigen::Index i = 0; i < out.positions.rows(); ++i) {
    for (int a = 0; a < 3; ++a) out.positions(i, a) += amplitude * random.Signed();
  }
  return out;
}

Result<PointCloud> QuantizeCoordinates(const PointCloud& cloud,
                                       const QuantizationOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  if (options.bits < 1 || options.bits > 32) {
    return InvalidArgument("bits must be in [1, 32], got " + std::to_string(options.bits));
  }
  const BoundingBox box = ComputeBoundingBox(cloud.positions);
  const double levels = std::ldexp(1.0, options.bits) - 1.0;  // steps across the box
  PointCloud out = cloud;
  for (int a = 0; a < 3; ++a) {
    const double extent = box.max[a] - box.min[a];
    if (extent <= 0) continue;  // a flat axis is already on its single level
    const double step = extent / levels;
    for (Eigen::Index i = 0; i < out.positions.rows(); ++i) {
      const double level = std::round((out.positions(i, a) - box.min[a]) / step);
      out.positions(i, a) = box.min[a] + level * step;
    }
  }
  return out;
}

}  // namespace pointmark
