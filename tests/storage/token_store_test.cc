#include "storage/token_store.h"

#include <gtest/gtest.h>

#include "storage/crypto.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::TempDir;

TEST(TokenStoreTest, CreateAuthenticateRevoke) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  NewToken pipeline, legal;
  PM_ASSERT_OK(escrow->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(pipeline, tx.tokens().Create("ingest", Role::kPipeline));
    PM_ASSIGN_OR_RETURN(legal, tx.tokens().Create("counsel", Role::kLegal));
    return tx.audit().Append({"init", "CreateToken", pipeline.info.id, "OK"}).status();
  }));
  EXPECT_EQ(pipeline.token.rfind("pmk_", 0), 0u);
  EXPECT_EQ(pipeline.token.size(), 4u + 43u);
  EXPECT_EQ(pipeline.info.id.rfind("tok_", 0), 0u);
  EXPECT_NE(pipeline.token, legal.token);

  Result<Principal> p = escrow->Authenticate(pipeline.token);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->token_id, pipeline.info.id);
  EXPECT_EQ(p->role, Role::kPipeline);
  EXPECT_EQ(escrow->Authenticate(legal.token)->role, Role::kLegal);

  std::string altered = pipeline.token;
  altered.back() = altered.back() == 'A' ? 'B' : 'A';
  for (const std::string& bad :
       {altered, std::string(), std::string("pmk_"), std::string(1000, 'x')}) {
    EXPECT_EQ(escrow->Authenticate(bad).status().code(), StatusCode::kUnauthenticated);
  }

  PM_ASSERT_OK(escrow->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(TokenInfo r, tx.tokens().Revoke(pipeline.info.id));
    EXPECT_TRUE(r.revoked_at_us.has_value());
    PM_ASSIGN_OR_RETURN(TokenInfo again, tx.tokens().Revoke(pipeline.info.id));
    EXPECT_EQ(again.revoked_at_us, r.revoked_at_us);
    EXPECT_EQ(tx.tokens().Revoke("tok_nope").status().code(), StatusCode::kNotFound);
    return tx.audit().Append({p->token_id, "RevokeToken", pipeline.info.id, "OK"}).status();
  }));
  EXPECT_EQ(escrow->Authenticate(pipeline.token).status().code(), StatusCode::kUnauthenticated);
  EXPECT_TRUE(escrow->Authenticate(legal.token).ok());

  PM_ASSERT_OK(escrow->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<TokenInfo> all, tx.tokens().List());
    EXPECT_EQ(all.size(), 2u);
    EXPECT_EQ(all[0].id, pipeline.info.id);
    EXPECT_EQ(all[0].name, "ingest");
    EXPECT_TRUE(all[0].revoked_at_us.has_value());
    // last used: the time of the token's latest audit entry (the revoke above).
    EXPECT_TRUE(all[0].last_used_us.has_value());
    EXPECT_FALSE(all[1].revoked_at_us.has_value());
    EXPECT_FALSE(all[1].last_used_us.has_value());
    return Status::Ok();
  }));
}

TEST(TokenStoreTest, OnlyHashesReachTheDatabase) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  std::vector<std::string> tokens;
  PM_ASSERT_OK(escrow->WithTransaction([&](Tx& tx) -> Status {
    for (int i = 0; i < 4; ++i) {
      PM_ASSIGN_OR_RETURN(NewToken t, tx.tokens().Create("t" + std::to_string(i), Role::kAdmin));
      tokens.push_back(t.token);
    }
    return tx.audit().Append({"init", "CreateToken", "", "OK"}).status();
  }));
  const std::string files = testing::DatabaseBytes(escrow->database_path());
  for (const std::string& t : tokens) {
    ASSERT_NE(files.find(Sha256(t)), std::string::npos);  // positive control: the hash is there
    EXPECT_EQ(files.find(t), std::string::npos);
    EXPECT_EQ(files.find(t.substr(4, 20)), std::string::npos);
    EXPECT_EQ(files.find(Base64UrlDecode(t.substr(4))->substr(0, 16)), std::string::npos);
  }
}

TEST(TokenStoreTest, RolesParse) {
  for (Role r : {Role::kPipeline, Role::kLegal, Role::kAdmin})
    EXPECT_EQ(*ParseRole(RoleName(r)), r);
  EXPECT_EQ(ParseRole("root").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::storage
