#include "storage/token_store.h"

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr char kTokenPrefix[] = "pmk_";
constexpr size_t kTokenSecretBytes = 32;
constexpr char kSelect[] =
    "SELECT t.id, t.name, t.role, t.created_at_us, t.revoked_at_us, "
    "(SELECT MAX(a.time_us) FROM audit_log a WHERE a.caller = t.id) FROM tokens t ";

TokenInfo ReadRow(const Statement& st) {
  TokenInfo t;
  t.id = st.ColumnText(0);
  t.name = st.ColumnText(1);
  // The CHECK constraint admits only the three names, so parsing cannot fail.
  Result<Role> role = ParseRole(st.ColumnText(2));
  t.role = role.ok() ? *role : Role::kPipeline;
  t.created_at_us = st.ColumnInt64(3);
  t.revoked_at_us = st.ColumnOptionalInt64(4);
  t.last_used_us = st.ColumnOptionalInt64(5);
  return t;
}

}  // namespace

std::string_view RoleName(Role role) {
  switch (role) {
    case Role::kPipeline:
      return "pipeline";
    case Role::kLegal:
      return "legal";
    case Role::kAdmin:
      return "admin";
  }
  return "unknown";
}

Result<Role> ParseRole(std::string_view name) {
  for (Role r : {Role::kPipeline, Role::kLegal, Role::kAdmin}) {
    if (RoleName(r) == name) return r;
  }
  return InvalidArgument("role '" + std::string(name.substr(0, 40)) +
                         "' is not one of pipeline, legal, admin");
}

TokenStore::TokenStore(Database* db, const Clock* clock) : db_(db), clock_(clock) {}

Result<NewToken> TokenStore::Create(std::string_view name, Role role) {
  if (name.empty() || name.size() > 128) {
    return InvalidArgument("token name has " + std::to_string(name.size()) +
                           " bytes, must have 1-128");
  }
  PM_ASSIGN_OR_RETURN(std::string id_bytes, RandomBytes(8));
  PM_ASSIGN_OR_RETURN(std::string secret, RandomBytes(kTokenSecretBytes));
  NewToken out;
  out.token = kTokenPrefix + Base64UrlEncode(secret);
  out.info.id = "tok_" + HexEncode(id_bytes);
  out.info.name = std::string(name);
  out.info.role = role;
  out.info.created_at_us = (*clock_)();
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare("INSERT INTO tokens (id, name, role, token_hash, "
                                                 "created_at_us) VALUES (?1, ?2, ?3, ?4, ?5)"));
  st.Bind(1, out.info.id)
      .Bind(2, name)
      .Bind(3, RoleName(role))
      .BindBlob(4, Sha256(out.token))
      .Bind(5, out.info.created_at_us);
  PM_RETURN_IF_ERROR(st.Run());
  return out;
}

Result<std::vector<TokenInfo>> TokenStore::List() {
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string(kSelect) + "ORDER BY t.seq"));
  std::vector<TokenInfo> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out.push_back(ReadRow(st));
  }
}

Result<TokenInfo> TokenStore::Get(std::string_view id) {
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string(kSelect) + "WHERE t.id = ?1"));
  st.Bind(1, id);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("token '" + std::string(id.substr(0, 40)) + "' does not exist");
  return ReadRow(st);
}

Result<TokenInfo> TokenStore::Revoke(std::string_view id) {
  PM_ASSIGN_OR_RETURN(TokenInfo info, Get(id));
  if (info.revoked_at_us.has_value()) return info;
  info.revoked_at_us = (*clock_)();
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("UPDATE tokens SET revoked_at_us = ?1 WHERE id = ?2"));
  st.Bind(1, *info.revoked_at_us).Bind(2, id);
  PM_RETURN_IF_ERROR(st.Run());
  return info;
}

Result<Principal> TokenStore::Authenticate(std::string_view token, std::string* revoked_id) {
  const Status denied = Unauthenticated("invalid or revoked token");
  if (revoked_id != nullptr) revoked_id->clear();
  if (token.size() > 256) return denied;
  const std::string digest = Sha256(token);
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT id, role, token_hash, revoked_at_us FROM tokens WHERE token_hash = ?1"));
  st.BindBlob(1, digest);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row || !ConstantTimeEquals(st.ColumnBlob(2), digest)) return denied;
  if (!st.IsNull(3)) {
    if (revoked_id != nullptr) *revoked_id = st.ColumnText(0);
    return denied;
  }
  Result<Role> role = ParseRole(st.ColumnText(1));
  if (!role.ok()) return denied;
  return Principal{st.ColumnText(0), *role};
}

}  // namespace pointmark::storage
