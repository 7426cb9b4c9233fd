#include "server/claim_evidence.h"

#include "core/report_json.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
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

}  // namespace pointmark::server
