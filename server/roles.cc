#include "server/roles.h"

#include <string>

namespace pointmark::server {

const std::array<RpcInfo, kRpcCount>& RpcTable() {
  // Columns: rpc, name, method, then pipeline / legal / admin allowed.
  static const std::array<RpcInfo, kRpcCount> table = {{
      {Rpc::kEmbed, "Embed", "/pointmark.v1.WatermarkService/Embed", true, false, true},
      {Rpc::kVerify, "Verify", "/pointmark.v1.WatermarkService/Verify", false, true, true},
      {Rpc::kIdentify, "Identify", "/pointmark.v1.WatermarkService/Identify", false, true, true},
      {Rpc::kTrace, "Trace", "/pointmark.v1.WatermarkService/Trace", false, true, true},
      {Rpc::kGetAsset, "GetAsset", "/pointmark.v1.AssetService/GetAsset", true, true, true},
      {Rpc::kListAssets, "ListAssets", "/pointmark.v1.AssetService/ListAssets", true, true, true},
      {Rpc::kCreateKey, "CreateKey", "/pointmark.v1.KeyService/CreateKey", false, false, true},
      {Rpc::kRotateKey, "RotateKey", "/pointmark.v1.KeyService/RotateKey", false, false, true},
      {Rpc::kListKeys, "ListKeys", "/pointmark.v1.KeyService/ListKeys", false, false, true},
      {Rpc::kSetKeyVersionEnabled, "SetKeyVersionEnabled",
       "/pointmark.v1.KeyService/SetKeyVersionEnabled", false, false, true},
      {Rpc::kRotateEvidenceKey, "RotateEvidenceKey", "/pointmark.v1.KeyService/RotateEvidenceKey",
       false, false, true},
      {Rpc::kGetClaim, "GetClaim", "/pointmark.v1.ClaimService/GetClaim", false, true, true},
      {Rpc::kListClaims, "ListClaims", "/pointmark.v1.ClaimService/ListClaims", false, true, true},
      {Rpc::kVerifyAuditLog, "VerifyAuditLog", "/pointmark.v1.ClaimService/VerifyAuditLog", false,
       false, true},
      {Rpc::kGetClaimReport, "GetClaimReport", "/pointmark.v1.ClaimService/GetClaimReport", false,
       true, true},
      {Rpc::kListEvidenceKeys, "ListEvidenceKeys", "/pointmark.v1.ClaimService/ListEvidenceKeys",
       false, true, true},
      {Rpc::kCreateToken, "CreateToken", "/pointmark.v1.TokenService/CreateToken", false, false,
       true},
      {Rpc::kListTokens, "ListTokens", "/pointmark.v1.TokenService/ListTokens", false, false, true},
      {Rpc::kRevokeToken, "RevokeToken", "/pointmark.v1.TokenService/RevokeToken", false, false,
       true},
      {Rpc::kCollectGarbage, "CollectGarbage", "/pointmark.v1.MaintenanceService/CollectGarbage",
       false, false, true},
  }};
  return table;
}

const RpcInfo& GetRpcInfo(Rpc rpc) { return RpcTable()[static_cast<size_t>(rpc)]; }

bool RoleAllows(Role role, Rpc rpc) {
  const RpcInfo& info = GetRpcInfo(rpc);
  switch (role) {
    case Role::kPipeline:
      return info.pipeline;
    case Role::kLegal:
      return info.legal;
    case Role::kAdmin:
      return info.admin;
  }
  return false;
}

Status CheckRole(Role role, Rpc rpc) {
  if (RoleAllows(role, rpc)) return Status::Ok();
  const RpcInfo& info = GetRpcInfo(rpc);
  std::string allowed;
  for (Role r : {Role::kPipeline, Role::kLegal, Role::kAdmin}) {
    if (!RoleAllows(r, rpc)) continue;
    if (!allowed.empty()) allowed += ", ";
    allowed += storage::RoleName(r);
  }
  return PermissionDenied("role " + std::string(storage::RoleName(role)) + " may not call " +
                          std::string(info.name) + " (allowed: " + allowed + ")");
}

}  // namespace pointmark::server
