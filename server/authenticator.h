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
  Result<storage::Principal> Authenticate(std::optional<std::string_view> authorization) const;

 private:
  storage::Escrow* escrow_;
};

// The token of "Bearer <token>" (scheme case-insensitive, one or more spaces);
// kUnauthenticated for anything else.
Result<std::string_view> ParseBearer(std::string_view authorization);

}  // namespace pointmark::server
