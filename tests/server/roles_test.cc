#include "server/roles.h"

#include <google/protobuf/descriptor.h>
#include <gtest/gtest.h>

#include <set>

#include "pointmark/v1/admin.pb.h"
#include "pointmark/v1/watermark.pb.h"

namespace pointmark::server {
namespace {

TEST(RolesTest, TableIsInEnumOrder) {
  for (int i = 0; i < kRpcCount; ++i) {
    EXPECT_EQ(static_cast<int>(RpcTable()[i].rpc), i) << RpcTable()[i].name;
  }
}

// Oracle: the services in the .proto files. Every method is in the table
// exactly once (an RPC added to a proto without a role row fails here).
TEST(RolesTest, CoversEveryMethodOfEveryPointmarkService) {
  const auto* pool = google::protobuf::DescriptorPool::generated_pool();
  std::set<std::string> from_proto;
  for (const char* service : {"pointmark.v1.WatermarkService", "pointmark.v1.AssetService",
                              "pointmark.v1.KeyService", "pointmark.v1.ClaimService",
                              "pointmark.v1.TokenService", "pointmark.v1.MaintenanceService"}) {
    const auto* desc = pool->FindServiceByName(service);
    ASSERT_NE(desc, nullptr) << service;
    for (int m = 0; m < desc->method_count(); ++m) {
      from_proto.insert("/" + desc->full_name() + "/" + desc->method(m)->name());
    }
  }
  std::set<std::string> from_table;
  for (const RpcInfo& info : RpcTable()) {
    EXPECT_TRUE(from_table.insert(std::string(info.full_method)).second) << info.full_method;
    EXPECT_TRUE(info.full_method.ends_with("/" + std::string(info.name))) << info.full_method;
  }
  EXPECT_EQ(from_table, from_proto);
}

TEST(RolesTest, AdminMayCallEverythingAndRolesFollowTheIssue) {
  for (const RpcInfo& info : RpcTable()) {
    EXPECT_TRUE(RoleAllows(Role::kAdmin, info.rpc)) << info.name;
  }
  EXPECT_TRUE(RoleAllows(Role::kPipeline, Rpc::kEmbed));
  EXPECT_FALSE(RoleAllows(Role::kPipeline, Rpc::kVerify));
  EXPECT_FALSE(RoleAllows(Role::kLegal, Rpc::kEmbed));
  EXPECT_TRUE(RoleAllows(Role::kLegal, Rpc::kVerify));
  EXPECT_FALSE(RoleAllows(Role::kPipeline, Rpc::kIdentify));
  EXPECT_TRUE(RoleAllows(Role::kLegal, Rpc::kIdentify));
  EXPECT_FALSE(RoleAllows(Role::kPipeline, Rpc::kTrace));
  EXPECT_TRUE(RoleAllows(Role::kLegal, Rpc::kTrace));
  EXPECT_TRUE(RoleAllows(Role::kLegal, Rpc::kListClaims));
  EXPECT_FALSE(RoleAllows(Role::kPipeline, Rpc::kGetClaim));
  EXPECT_FALSE(RoleAllows(Role::kLegal, Rpc::kVerifyAuditLog));
  for (Rpc rpc : {Rpc::kGetAsset, Rpc::kListAssets}) {
    EXPECT_TRUE(RoleAllows(Role::kPipeline, rpc));
    EXPECT_TRUE(RoleAllows(Role::kLegal, rpc));
  }
  for (Rpc rpc : {Rpc::kCreateKey, Rpc::kRotateKey, Rpc::kListKeys, Rpc::kSetKeyVersionEnabled,
                  Rpc::kCreateToken, Rpc::kListTokens, Rpc::kRevokeToken, Rpc::kCollectGarbage}) {
    EXPECT_FALSE(RoleAllows(Role::kPipeline, rpc));
    EXPECT_FALSE(RoleAllows(Role::kLegal, rpc));
  }
}

TEST(RolesTest, CheckRoleNamesTheRoleAndTheAllowedOnes) {
  EXPECT_TRUE(CheckRole(Role::kPipeline, Rpc::kEmbed).ok());
  Status s = CheckRole(Role::kLegal, Rpc::kEmbed);
  EXPECT_EQ(s.code(), StatusCode::kPermissionDenied);
  EXPECT_NE(s.message().find("legal"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("pipeline, admin"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace pointmark::server
