#include "server/authenticator.h"

#include <cctype>

namespace pointmark::server {

Result<std::string_view> ParseBearer(std::string_view value) {
  constexpr std::string_view kScheme = "bearer";
  bool scheme_ok = value.size() > kScheme.size();
  for (size_t i = 0; scheme_ok && i < kScheme.size(); ++i) {
    scheme_ok = std::tolower(static_cast<unsigned char>(value[i])) == kScheme[i];
  }
  if (!scheme_ok || value[kScheme.size()] != ' ') {
    return Unauthenticated("authorization metadata must be 'Bearer <token>'");
  }
  std::string_view token = value.substr(kScheme.size());
  while (!token.empty() && token.front() == ' ') token.remove_prefix(1);
  while (!token.empty() && (token.back() == ' ' || token.back() == '\r')) token.remove_suffix(1);
  if (token.empty()) return Unauthenticated("authorization metadata has an empty bearer token");
  return token;
}

Result<storage::Principal> Authenticator::Authenticate(
    std::optional<std::string_view> authorization, std::string* revoked_id) const {
  if (revoked_id != nullptr) revoked_id->clear();
  if (!authorization.has_value()) {
    return Unauthenticated("missing 'authorization: Bearer <token>' metadata");
  }
  PM_ASSIGN_OR_RETURN(std::string_view token, ParseBearer(*authorization));
  return escrow_->Authenticate(token, revoked_id);
}

Status RequireNotRevoked(storage::Tx& tx, const storage::Principal& caller) {
  Result<storage::TokenInfo> token = tx.tokens().Get(caller.token_id);
  if (!token.ok() && token.status().code() != StatusCode::kNotFound) return token.status();
  if (!token.ok() || token->revoked_at_us.has_value()) {
    return Unauthenticated("the token was revoked while the call was running; nothing was stored");
  }
  return Status::Ok();
}

}  // namespace pointmark::server
