#include "report/claim_views.h"

#include <cmath>
#include <limits>

#include "evidence/views.h"

namespace pointmark::report {

OriginalSample SampleOriginal(const PointCloud& original,
                              const std::vector<std::vector<int32_t>>& patches) {
  OriginalSample s;
  if (original.size() == 0) return s;
  s.bbox_min = original.positions.colwise().minCoeff();
  s.bbox_max = original.positions.colwise().maxCoeff();
  std::vector<int32_t> patch_of(static_cast<size_t>(original.size()), -1);
  for (size_t p = 0; p < patches.size(); ++p) {
    for (int32_t i : patches[p]) {
      if (i >= 0 && i < original.size()) patch_of[static_cast<size_t>(i)] = static_cast<int32_t>(p);
    }
  }
  for (size_t i : evidence::SampleIndices(static_cast<size_t>(original.size()), kViewPoints)) {
    s.points.push_back(
        original.positions.row(static_cast<Eigen::Index>(i)).transpose().cast<float>());
    s.patch.push_back(patch_of[i]);
  }
  return s;
}

Result<nlohmann::json> ViewsOf(const OriginalSample& original, const PointCloud& suspect,
                               const VerifyReport& report) {
  evidence::Views v;
  for (int k = 0; k < 3; ++k) {
    v.bbox_min[k] = original.bbox_min[k];
    v.bbox_max[k] = original.bbox_max[k];
  }
  for (const Eigen::Vector3f& q : original.points) v.original.push_back({q.x(), q.y(), q.z()});
  for (size_t i : evidence::SampleIndices(static_cast<size_t>(suspect.size()), kViewPoints)) {
    const Eigen::Vector3f q = (report.registration_linear *
                                   suspect.positions.row(static_cast<Eigen::Index>(i)).transpose() +
                               report.registration_translation)
                                  .cast<float>();
    v.suspect.push_back({q.x(), q.y(), q.z()});
    // The nearest sampled original point says which patch it lies in
    // (3,000 x 3,000 distances: milliseconds, no index needed).
    float best = std::numeric_limits<float>::infinity();
    int32_t patch = -1;
    for (size_t j = 0; j < original.points.size(); ++j) {
      const float d = (original.points[j] - q).squaredNorm();
      if (d < best) {
        best = d;
        patch = original.patch[j];
      }
    }
    const bool tested = patch >= 0 && static_cast<size_t>(patch) < report.patches.size() &&
                        !report.patches[static_cast<size_t>(patch)].missing;
    v.suspect_evidence.push_back(tested ? std::optional<float>(static_cast<float>(
                                              report.patches[static_cast<size_t>(patch)].z_score))
                                        : std::nullopt);
  }
  return evidence::EncodeViews(v);
}

}  // namespace pointmark::report
