#include "evidence/report_check.h"

#include "evidence/base64.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"

namespace pointmark::evidence {
namespace {

size_t FirstDifference(std::string_view a, std::string_view b) {
  size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  return i;
}

// Why the signature block does not belong to `payload`'s signer, or "".
std::string SignerMismatch(const nlohmann::json& payload, const ReportSignature& sig) {
  const nlohmann::json& key = payload["claim"].value("evidence_key", nlohmann::json());
  if (!key.is_object() || !key.contains("version") || !key.contains("public_key_sha256")) {
    return "the signed payload names no evidence key";
  }
  if (key["version"] != sig.key_version || key["public_key_sha256"] != sig.public_key_sha256) {
    return "the signature block names another evidence key than the signed payload";
  }
  return "";
}

}  // namespace

Result<ReportCheck> CheckReport(std::string_view html, std::string_view public_key) {
  PM_ASSIGN_OR_RETURN(EmbeddedReport embedded, ExtractReport(html));
  ReportCheck out;
  Result<nlohmann::json> payload = ParsePayload(embedded.payload);
  if (!payload.ok()) {
    out.problem = "the embedded payload is not a claim payload: " + payload.status().message();
    return out;
  }
  out.claim_id = (*payload)["claim"]["id"].get<std::string>();
  out.decision = (*payload)["decision"].get<std::string>();
  if (!embedded.signature.has_value()) {
    out.problem = "the report is unsigned (a local check by pointmark-lab): it is not evidence";
    return out;
  }
  const ReportSignature& sig = *embedded.signature;
  out.key_version = sig.key_version;
  if (sig.algorithm != "ed25519") {
    out.problem = "unknown signature algorithm '" + sig.algorithm.substr(0, 40) + "'";
    return out;
  }
  if (std::string mismatch = SignerMismatch(*payload, sig); !mismatch.empty()) {
    out.problem = mismatch;
    return out;
  }
  if (Sha256Hex(public_key) != sig.public_key_sha256) {
    out.problem = "signed by evidence key version " + std::to_string(sig.key_version) +
                  " (public key SHA-256 " + sig.public_key_sha256.substr(0, 64) +
                  "), not by the given key (" + Sha256Hex(public_key) + ")";
    return out;
  }
  Result<std::string> raw = Base64Decode(sig.signature_base64);
  if (!raw.ok() || !Ed25519Verify(public_key, embedded.payload, *raw)) {
    out.problem = "the signature does not match the payload: the claim's content was changed";
    return out;
  }
  // The signature covers the payload; the page must be what it renders to.
  PM_ASSIGN_OR_RETURN(std::string rendered, RenderReportHtml(embedded.payload, sig));
  if (rendered != html) {
    out.problem = "the page differs from what its signed payload renders to, from byte " +
                  std::to_string(FirstDifference(rendered, html)) + ": something shown was edited";
    return out;
  }
  out.authentic = true;
  return out;
}

}  // namespace pointmark::evidence
