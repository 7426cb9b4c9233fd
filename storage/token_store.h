// Bearer tokens with a role.
//
// A token is "pmk_" + base64url(32 random bytes) (47 characters). It is
// returned once, by Create; the database keeps only SHA-256(token). Lookup is
// by that hash (an index probe on a digest of a secret leaks nothing useful);
// the stored digest is then compared again in constant time.
// "last used" is the latest audit entry whose caller is the token's id.
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"

namespace pointmark::storage {

enum class Role { kPipeline, kLegal, kAdmin };
std::string_view RoleName(Role role);           // "pipeline" / "legal" / "admin"
Result<Role> ParseRole(std::string_view name);  // kInvalidArgument otherwise

struct TokenInfo {
  std::string id;  // "tok_" + 16 hex chars; also the audit caller name
  std::string name;
  Role role = Role::kPipeline;
  int64_t created_at_us = 0;
  std::optional<int64_t> revoked_at_us;
  std::optional<int64_t> last_used_us;
};

struct NewToken {
  TokenInfo info;
  std::string token;  // the secret; shown once, never stored
};

struct Principal {
  std::string token_id;
  Role role = Role::kPipeline;
};

class TokenStore {
 public:
  // Constructed by Escrow; pointers must outlive this.
  TokenStore(Database* db, const Clock* clock);

  // `name` is a free-form label, 1-128 bytes.
  Result<NewToken> Create(std::string_view name, Role role);
  // All tokens, revoked included, oldest first.
  Result<std::vector<TokenInfo>> List();
  Result<TokenInfo> Get(std::string_view id);
  // kNotFound for an unknown id; revoking a revoked token is OK (keeps the first time).
  Result<TokenInfo> Revoke(std::string_view id);
  // kUnauthenticated for an unknown, malformed or revoked token (one message
  // for all three, so a caller learns nothing about which). For a revoked
  // token, `*revoked_id` (if given) is set to its id, so that its use after
  // revocation can be audited under that id; it is cleared otherwise.
  Result<Principal> Authenticate(std::string_view token, std::string* revoked_id = nullptr);

 private:
  Database* db_;
  const Clock* clock_;
};

}  // namespace pointmark::storage
