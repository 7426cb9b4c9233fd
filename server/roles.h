// Who may call what: the role table of every RPC.
//
// A bearer token carries one role. The table is the single source of truth
// for authorization; handlers only name their Rpc, and docs/api.md restates
// it. Health checking and server reflection are not in it: they need no token.
#pragma once

#include <array>
#include <string_view>

#include "base/status.h"
#include "storage/token_store.h"

namespace pointmark::server {

// The roles are storage's (a token row carries one).
using storage::Role;

enum class Rpc {
  kEmbed,
  kVerify,
  kIdentify,
  kTrace,
  kGetAsset,
  kListAssets,
  kCreateKey,
  kRotateKey,
  kListKeys,
  kSetKeyVersionEnabled,
  kRotateEvidenceKey,
  kGetClaim,
  kListClaims,
  kVerifyAuditLog,
  kGetClaimReport,
  kListEvidenceKeys,
  kCreateToken,
  kListTokens,
  kRevokeToken,
  kCollectGarbage,
};
inline constexpr int kRpcCount = 20;

struct RpcInfo {
  Rpc rpc;
  std::string_view name;         // "Embed"
  std::string_view full_method;  // "/pointmark.v1.WatermarkService/Embed"
  bool pipeline = false;
  bool legal = false;
  bool admin = false;
};

// One entry per Rpc, in enum order.
const std::array<RpcInfo, kRpcCount>& RpcTable();
const RpcInfo& GetRpcInfo(Rpc rpc);

bool RoleAllows(Role role, Rpc rpc);

// OK when `role` may call `rpc`; else kPermissionDenied naming both and the
// roles that would be allowed.
Status CheckRole(Role role, Rpc rpc);

}  // namespace pointmark::server
