#include "storage/claim_store.h"

#include <cmath>

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr char kPageKind[] = "claim";
constexpr char kColumns[] =
    "seq, id, asset_id, created_at_us, caller, suspect_sha256, decision, p_value, c_hat, "
    "report_json, registration_method, payload, signature, evidence_key_version";

Claim ReadRow(const Statement& st) {
  Claim c;
  c.id = st.ColumnText(1);
  c.asset_id = st.ColumnText(2);
  c.created_at_us = st.ColumnInt64(3);
  c.caller = st.ColumnText(4);
  c.suspect_sha256 = st.ColumnText(5);
  c.decision = st.ColumnText(6) == "present" ? Decision::kPresent : Decision::kAbsent;
  c.p_value = st.ColumnDouble(7);
  c.c_hat = st.ColumnDouble(8);
  c.report_json = st.ColumnText(9);
  c.registration_method = st.ColumnText(10);
  if (!st.IsNull(11)) {
    c.evidence = ClaimEvidence{st.ColumnText(11), st.ColumnBlob(12), st.ColumnInt64(13)};
  }
  return c;
}

}  // namespace

std::string_view DecisionName(Decision d) { return d == Decision::kPresent ? "present" : "absent"; }

Result<Decision> ParseDecision(std::string_view name) {
  if (name == "present") return Decision::kPresent;
  if (name == "absent") return Decision::kAbsent;
  return InvalidArgument("decision '" + std::string(name.substr(0, 40)) +
                         "' is not one of present, absent");
}

ClaimStore::ClaimStore(Database* db, const Clock* clock) : db_(db), clock_(clock) {}

Result<Claim> ClaimStore::Record(const NewClaim& claim) {
  if (!IsSha256Hex(claim.suspect_sha256)) {
    return InvalidArgument("suspect_sha256 must be 64 lowercase hex characters");
  }
  if (!(claim.p_value >= 0.0 && claim.p_value <= 1.0)) {
    return InvalidArgument("p_value is " + std::to_string(claim.p_value) + ", must be in [0, 1]");
  }
  if (!std::isfinite(claim.c_hat)) return InvalidArgument("c_hat must be finite");
  Claim out;
  static_cast<NewClaim&>(out) = claim;
  PM_ASSIGN_OR_RETURN(std::string id_bytes, RandomBytes(8));
  out.id = "clm_" + HexEncode(id_bytes);
  out.created_at_us = (*clock_)();
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(
          "INSERT INTO claims (id, asset_id, created_at_us, caller, suspect_sha256, decision, "
          "p_value, c_hat, report_json, registration_method) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"));
  st.Bind(1, out.id)
      .Bind(2, out.asset_id)
      .Bind(3, out.created_at_us)
      .Bind(4, out.caller)
      .Bind(5, out.suspect_sha256)
      .Bind(6, DecisionName(out.decision))
      .Bind(7, out.p_value)
      .Bind(8, out.c_hat)
      .Bind(9, out.report_json)
      .Bind(10, out.registration_method);
  Status s = st.Run();
  if (s.code() == StatusCode::kFailedPrecondition) {
    return FailedPrecondition("asset '" + claim.asset_id.substr(0, 40) + "' does not exist");
  }
  PM_RETURN_IF_ERROR(s);
  return out;
}

Status ClaimStore::AttachEvidence(std::string_view id, const ClaimEvidence& evidence) {
  PM_ASSIGN_OR_RETURN(Statement find,
                      db_->Prepare("SELECT payload IS NULL FROM claims WHERE id = ?1"));
  find.Bind(1, id);
  PM_ASSIGN_OR_RETURN(bool row, find.Step());
  if (!row) return NotFound("claim '" + std::string(id.substr(0, 40)) + "' does not exist");
  if (find.ColumnInt64(0) == 0) {
    return FailedPrecondition("claim '" + std::string(id) + "' is signed already");
  }
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("UPDATE claims SET payload = ?2, signature = ?3, "
                                   "evidence_key_version = ?4 WHERE id = ?1 AND payload IS NULL"));
  st.Bind(1, id)
      .Bind(2, evidence.payload)
      .BindBlob(3, evidence.signature)
      .Bind(4, evidence.key_version);
  return st.Run();
}

Result<Claim> ClaimStore::Get(std::string_view id) {
  PM_ASSIGN_OR_RETURN(
      Statement st, db_->Prepare(std::string("SELECT ") + kColumns + " FROM claims WHERE id = ?1"));
  st.Bind(1, id);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("claim '" + std::string(id.substr(0, 40)) + "' does not exist");
  return ReadRow(st);
}

Result<Page<Claim>> ClaimStore::List(const ListClaimsOptions& options) {
  PM_ASSIGN_OR_RETURN(int page_size, EffectivePageSize(options.page_size));
  PM_ASSIGN_OR_RETURN(int64_t after, DecodePageToken(kPageKind, options.page_token));
  std::string sql = std::string("SELECT ") + kColumns + " FROM claims WHERE seq > ?1";
  if (options.asset_id.has_value()) sql += " AND asset_id = ?2";
  if (options.from_us.has_value()) sql += " AND created_at_us >= ?3";
  if (options.to_us.has_value()) sql += " AND created_at_us < ?4";
  if (options.decision.has_value()) sql += " AND decision = ?5";
  sql += " ORDER BY seq LIMIT ?6";
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(sql));
  st.Bind(1, after).Bind(6, page_size + 1);  // one extra row: is there another page?
  if (options.asset_id.has_value()) st.Bind(2, *options.asset_id);
  if (options.from_us.has_value()) st.Bind(3, *options.from_us);
  if (options.to_us.has_value()) st.Bind(4, *options.to_us);
  if (options.decision.has_value()) st.Bind(5, DecisionName(*options.decision));
  return CollectPage<Claim>(st, page_size, kPageKind, ReadRow);
}

}  // namespace pointmark::storage
