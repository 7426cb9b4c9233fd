#include "server/claim_evidence.h"

#include <limits>

#include "core/report_json.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/views.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

using nlohmann::json;

json AssetJson(const storage::Asset& a) {
  json params = json::parse(a.params_json, nullptr, /*allow_exceptions=*/false);
  return json{{"id", a.id},
              {"name", a.name},
              {"recipient", a.recipient},
              {"original_sha256", a.input_sha256},
              {"marked_sha256", a.marked_blob},
              {"original_points", a.point_count},
              {"key_name", a.key_name},
              {"key_version", a.key_version},
              {"params", params.is_discarded() ? json() : params}};
}

}  // namespace

Status SignClaim(storage::Tx& tx, const ClaimSubject& s) {
  PM_ASSIGN_OR_RETURN(storage::EvidenceSigningKey key, tx.evidence_keys().Signer());
  json result = json::parse(s.result_json, nullptr, /*allow_exceptions=*/false);
  if (result.is_discarded() || !result.is_object()) {
    return Internal("claim " + s.claim->id + ": its report is not a JSON object");
  }
  json payload{
      {"format", std::string(evidence::kClaimFormat)},
      {"signed", true},
      {"claim",
       {{"id", s.claim->id},
        {"kind", s.kind},
        {"created_at", evidence::Rfc3339Micros(s.claim->created_at_us)},
        {"caller", s.claim->caller},
        {"issuer", "pointmark-server"},
        {"audit", {{"seq", s.audit->seq}, {"hash", storage::HexEncode(s.audit->entry_hash)}}},
        {"evidence_key",
         {{"version", key.version}, {"public_key_sha256", evidence::Sha256Hex(key.public_key)}}}}},
      {"decision", std::string(storage::DecisionName(s.claim->decision))},
      {"p_threshold", JsonNumber(s.p_threshold)},
      {"asset", s.asset != nullptr ? AssetJson(*s.asset) : json()},
      {"suspect",
       {{"name", s.suspect_name}, {"sha256", s.suspect_sha256}, {"points", s.suspect_points}}},
      {"result", std::move(result)},
      {"views", s.views.has_value() ? *s.views : json()}};
  storage::ClaimEvidence e;
  e.payload = evidence::CanonicalJson(payload);
  PM_ASSIGN_OR_RETURN(e.signature, evidence::Ed25519Sign(key.seed, e.payload));
  e.key_version = key.version;
  return tx.claims().AttachEvidence(s.claim->id, e);
}

Result<json> ViewsOf(const PointCloud& original, const std::vector<std::vector<int32_t>>& patches,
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

}  // namespace pointmark::server
