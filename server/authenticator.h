// Bearer-token authentication of one call (authorization is CheckRole in
// roles.h, a separate step so a denied caller is still known by token id).
//
// The handler passes the value of the "authorization" metadata entry (if any);
// the token is looked up by hash in the escrow. Unknown, malformed, revoked
// and missing tokens are kUnauthenticated. The token itself never appears in a
// message or log line; callers are named by token id.
//
// Thread safety: thread-safe (the escrow is).
#pragma once

#include <optional>
#include <string_view>

#include "base/status.h"
#include "storage/escrow.h"

namespace pointmark::server {

class Authenticator {
 public:
  explicit Authenticator(storage::Escrow* escrow) : escrow_(escrow) {}

  // `authorization`: the metadata value, e.g. "Bearer pmk_...", or nullopt.
  // A revoked token's id goes to `*revoked_id` (if given; cleared otherwise),
  // for the audit entry of its refusal (TokenStore::Authenticate).
  Result<storage::Principal> Authenticate(std::optional<std::string_view> authorization,
                                          std::string* revoked_id = nullptr) const;

 private:
  storage::Escrow* escrow_;
};

// kUnauthenticated when `caller`'s token has been revoked since the call
// authenticated. Upload RPCs call it inside the transaction that commits their
// work (asset, claim): RevokeToken's transaction is serialised with that one,
// so a token revoked before the commit gets no work accepted however long its
// call ran, and a call committed first finished before the revocation.
Status RequireNotRevoked(storage::Tx& tx, const storage::Principal& caller);

// The token of "Bearer <token>" (scheme case-insensitive, one or more spaces);
// kUnauthenticated for anything else.
Result<std::string_view> ParseBearer(std::string_view authorization);

}  // namespace pointmark::server
