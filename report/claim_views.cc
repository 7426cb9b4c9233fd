#include "report/claim_views.h"

#include <cmath>
#include <limits>

#include "evidence/views.h"

namespace pointmark::report {

Result<nlohmann::json> ViewsOf(const PointCloud& original,
                               const std::vector<std::vector<int32_t>>& patches,
                               const PointCloud& suspect, const VerifyReport& report) {
  evidence::Views v;
  const Eigen::Vector3d lo = original.positions.colwise().minCoeff();
  const Eigen::Vector3d hi = original.positions.colwise().maxCoeff();
  for (int k = 0; k < 3; ++k) {
    v.bbox_min[k] = lo[k];
    v.bbox_max[k] = hi[k];
  }
  // Each original point's patch z-score (NaN: in no tested patch).
  std::vector<double> point_z(static_cast<size_t>(original.size()),
                              std::numeric_limits<double>::quiet_NaN());
  for (size_t p = 0; p < patches.size() && p < report.patches.size(); ++p) {
    if (report.patches[p].missing) continue;
    for (int32_t i : patches[p]) {
      if (i >= 0 && i < original.size())
        point_z[static_cast<size_t>(i)] = report.patches[p].z_score;
    }
  }
  const std::vector<size_t> os =
      evidence::SampleIndices(static_cast<size_t>(original.size()), kViewPoints);
  for (size_t i : os) {
    const Eigen::Vector3d q = original.positions.row(static_cast<Eigen::Index>(i));
    v.original.push_back(
        {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())});
  }
  for (size_t i : evidence::SampleIndices(static_cast<size_t>(suspect.size()), kViewPoints)) {
    const Eigen::Vector3d q = report.registration_linear *
                                  suspect.positions.row(static_cast<Eigen::Index>(i)).transpose() +
                              report.registration_translation;
    v.suspect.push_back(
        {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z())});
    // The nearest sampled original point says which patch it lies in
    // (3,000 x 3,000 distances: milliseconds, no index needed).
    double best = std::numeric_limits<double>::infinity();
    size_t nearest = 0;
    for (size_t j = 0; j < os.size(); ++j) {
      const double d =
          (original.positions.row(static_cast<Eigen::Index>(os[j])).transpose() - q).squaredNorm();
      if (d < best) {
        best = d;
        nearest = os[j];
      }
    }
    const double z = os.empty() ? std::numeric_limits<double>::quiet_NaN() : point_z[nearest];
    v.suspect_evidence.push_back(std::isnan(z) ? std::nullopt
                                               : std::optional<float>(static_cast<float>(z)));
  }
  return evidence::EncodeViews(v);
}

}  // namespace pointmark::report
