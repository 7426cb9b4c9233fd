// AssetAdmin, KeyAdmin, TokenAdmin, ClaimAdmin and the Authenticator on a real
// escrow in a temp dir, without gRPC.
#include "server/admin_services.h"

#include <gtest/gtest.h>

#include <set>

#include "core/report_json.h"
#include "server/authenticator.h"
#include "server_test_util.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;
using testing::Query;

int64_t AuditCount(storage::Escrow* escrow) {
  auto v = escrow->VerifyAuditLog();
  EXPECT_TRUE(v.ok());
  return v.ok() ? v->entries_checked : -1;
}

std::string LastAuditRpc(storage::Escrow* escrow) {
  std::string rpc;
  Status s = escrow->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(rpc,
                        tx.db().QueryText("SELECT rpc FROM audit_log ORDER BY seq DESC LIMIT 1"));
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return rpc;
}

TEST(AuthenticatorTest, BearerTokensAndTheirFailures) {
  EscrowFixture f;
  Authenticator auth(f.escrow());
  auto ok = auth.Authenticate("Bearer " + f.Secret(Role::kLegal));
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->role, Role::kLegal);
  EXPECT_TRUE(auth.Authenticate("bearer   " + f.Secret(Role::kAdmin)).ok());
  for (std::optional<std::string> bad :
       {std::optional<std::string>(), std::optional<std::string>("Bearer"),
        std::optional<std::string>("Bearer "), std::optional<std::string>("Basic abc"),
        std::optional<std::string>(f.Secret(Role::kAdmin)),
        std::optional<std::string>("Bearer pmk_not_a_real_token")}) {
    auto r = auth.Authenticate(bad);
    ASSERT_FALSE(r.ok()) << bad.value_or("(none)");
    EXPECT_EQ(r.status().code(), StatusCode::kUnauthenticated);
    // The message never echoes the presented token.
    EXPECT_EQ(r.status().message().find(f.Secret(Role::kAdmin)), std::string::npos);
  }
}

TEST(KeyAdminTest, CreateRotateListDisableEnableAreAudited) {
  EscrowFixture f;
  KeyAdmin keys(f.escrow());
  CallContext admin = f.Call(Role::kAdmin);
  int64_t audits = AuditCount(f.escrow());

  auto v1 = keys.Create(admin, "partner");
  ASSERT_TRUE(v1.ok()) << v1.status().ToString();
  EXPECT_EQ(v1->version, 1);
  EXPECT_TRUE(v1->primary);
  EXPECT_EQ(keys.Create(admin, "partner").status().code(), StatusCode::kAlreadyExists);
  EXPECT_EQ(keys.Create(admin, "Bad Name!").status().code(), StatusCode::kInvalidArgument);

  auto v2 = keys.Rotate(admin, "partner");
  ASSERT_TRUE(v2.ok());
  EXPECT_EQ(v2->version, 2);
  EXPECT_TRUE(v2->primary);
  EXPECT_EQ(keys.Rotate(admin, "nosuchkey").status().code(), StatusCode::kNotFound);

  auto listed = keys.List(admin, "partner");
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->size(), 2u);
  EXPECT_FALSE((*listed)[0].primary);
  EXPECT_TRUE((*listed)[1].primary);
  auto all = keys.List(admin, "");
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 3u);  // default:1 + partner:1,2

  // The primary cannot be disabled; an older version can, and back.
  EXPECT_EQ(keys.SetEnabled(admin, "partner", 2, false).status().code(),
            StatusCode::kFailedPrecondition);
  auto off = keys.SetEnabled(admin, "partner", 1, false);
  ASSERT_TRUE(off.ok());
  EXPECT_EQ(off->state, storage::KeyState::kDisabled);
  EXPECT_EQ(LastAuditRpc(f.escrow()), "DisableKeyVersion");
  auto on = keys.SetEnabled(admin, "partner", 1, true);
  ASSERT_TRUE(on.ok());
  EXPECT_EQ(on->state, storage::KeyState::kActive);
  EXPECT_EQ(keys.SetEnabled(admin, "partner", 0, true).status().code(),
            StatusCode::kInvalidArgument);

  // Successful calls: Create, Rotate, List x2, Disable, Enable = 6 entries.
  EXPECT_EQ(AuditCount(f.escrow()), audits + 6);
}

TEST(TokenAdminTest, CreatedTokenAuthenticatesUntilRevoked) {
  EscrowFixture f;
  TokenAdmin tokens(f.escrow());
  Authenticator auth(f.escrow());
  CallContext admin = f.Call(Role::kAdmin);

  auto made = tokens.Create(admin, "", "pipeline");
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  EXPECT_EQ(made->info.name, "pipeline");  // unnamed tokens take the role's name
  EXPECT_EQ(made->info.role, Role::kPipeline);
  auto who = auth.Authenticate("Bearer " + made->token);
  ASSERT_TRUE(who.ok());
  EXPECT_EQ(who->token_id, made->info.id);

  auto listed = tokens.List(admin);
  ASSERT_TRUE(listed.ok());
  EXPECT_EQ(listed->size(), 4u);

  auto revoked = tokens.Revoke(admin, made->info.id);
  ASSERT_TRUE(revoked.ok());
  EXPECT_TRUE(revoked->revoked_at_us.has_value());
  EXPECT_EQ(auth.Authenticate("Bearer " + made->token).status().code(),
            StatusCode::kUnauthenticated);
  EXPECT_EQ(tokens.Revoke(admin, "tok_0000000000000000").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(tokens.Create(admin, "x", "root").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(LastAuditRpc(f.escrow()), "RevokeToken");
}

// Asset rows made directly in storage (with real blobs), to test paging
// without running the method.
std::vector<std::string> InsertAssets(storage::Escrow* escrow, int n) {
  std::vector<std::string> ids;
  for (int i = 0; i < n; ++i) {
    std::string bytes = "asset bytes " + std::to_string(i);
    auto hash = escrow->blobs().Put(bytes);
    EXPECT_TRUE(hash.ok());
    storage::NewAsset row;
    row.name = "a" + std::to_string(i);
    row.input_format = "ply";
    row.input_sha256 = *hash;
    row.original_blob = row.marked_blob = row.record_blob = *hash;
    row.key_name = "default";
    row.key_version = 1;
    row.params_json = ParamsToJson(WatermarkParams{}).dump();
    row.distortion_json = DistortionToJson(Distortion{.rms = 0.5}).dump();
    row.point_count = 100 + i;
    Status s = escrow->WithTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(auto made, tx.assets().Create(row));
      ids.push_back(made.asset.id);
      return tx.audit().Append({"test", "Insert", made.asset.id, "OK"}).status();
    });
    EXPECT_TRUE(s.ok()) << s.ToString();
  }
  return ids;
}

TEST(AssetAdminTest, GetAndPagedListSeeEveryAssetOnce) {
  EscrowFixture f;
  std::vector<std::string> ids = InsertAssets(f.escrow(), 5);
  AssetAdmin assets(f.escrow(), ServiceOptions{});
  CallContext legal = f.Call(Role::kLegal);

  auto one = assets.Get(legal, ids[2]);
  ASSERT_TRUE(one.ok()) << one.status().ToString();
  EXPECT_EQ(one->asset.point_count, 102);
  EXPECT_EQ(one->params.bits, WatermarkParams{}.bits);
  EXPECT_DOUBLE_EQ(one->distortion.rms, 0.5);
  EXPECT_EQ(LastAuditRpc(f.escrow()), "GetAsset");
  EXPECT_EQ(assets.Get(legal, "ast_0000000000000000").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(assets.Get(legal, "").status().code(), StatusCode::kInvalidArgument);

  std::set<std::string> seen;
  std::string token;
  int pages = 0;
  do {
    auto page = assets.List(legal, 2, token);
    ASSERT_TRUE(page.ok()) << page.status().ToString();
    EXPECT_LE(page->items.size(), 2u);
    for (const AssetView& v : page->items) EXPECT_TRUE(seen.insert(v.asset.id).second);
    token = page->next_page_token;
    ASSERT_LT(++pages, 10);
  } while (!token.empty());
  EXPECT_EQ(seen, std::set<std::string>(ids.begin(), ids.end()));
  EXPECT_EQ(assets.List(legal, 501, "").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(assets.List(legal, 2, "garbage!").status().code(), StatusCode::kInvalidArgument);
}

TEST(ClaimAdminTest, FiltersAreValidatedAndUnknownClaimsAreNotFound) {
  EscrowFixture f;
  ClaimAdmin claims(f.escrow(), ServiceOptions{});
  CallContext legal = f.Call(Role::kLegal);
  auto empty = claims.List(legal, {});
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_TRUE(empty->items.empty());
  EXPECT_EQ(claims.List(legal, Query("", "maybe", 0)).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(claims.List(legal, Query("", "", 100000)).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(claims.Get(legal, "clm_0000000000000000").status().code(), StatusCode::kNotFound);
}

// A claim recorded before claims were signed (schema v3) has no payload: its
// report is refused with the reason, not rendered from nothing; an unknown
// claim is NOT_FOUND. The evidence keys list the fixture's version 1.
TEST(ClaimAdminTest, AClaimWithoutASignedPayloadHasNoReport) {
  EscrowFixture f;
  const std::vector<std::string> assets = InsertAssets(f.escrow(), 1);
  std::string claim_id;
  ASSERT_TRUE(f.escrow()
                  ->WithTransaction([&](storage::Tx& tx) -> Status {
                    storage::NewClaim c;
                    c.asset_id = assets[0];
                    c.caller = "tok_legal";
                    c.suspect_sha256 = std::string(64, 'a');
                    PM_ASSIGN_OR_RETURN(storage::Claim claim, tx.claims().Record(c));
                    claim_id = claim.id;
                    return tx.audit().Append({"test", "Verify", claim.id, "OK"}).status();
                  })
                  .ok());
  ClaimAdmin claims(f.escrow(), ServiceOptions{});
  CallContext legal = f.Call(Role::kLegal);
  Result<ClaimReportOutcome> old = claims.Report(legal, claim_id);
  EXPECT_EQ(old.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(old.status().message().find("before claims were signed"), std::string::npos)
      << old.status().ToString();
  EXPECT_EQ(claims.Report(legal, "clm_0000000000000000").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(claims.Report(legal, "").status().code(), StatusCode::kInvalidArgument);
  Result<std::vector<storage::EvidenceKeyInfo>> keys = claims.EvidenceKeys(legal);
  ASSERT_TRUE(keys.ok());
  ASSERT_EQ(keys->size(), 1u);
  EXPECT_EQ(LastAuditRpc(f.escrow()), "ListEvidenceKeys");
}

TEST(ClaimAdminTest, VerifyAuditLogDetectsAnEditedEntry) {
  EscrowFixture f;
  ClaimAdmin claims(f.escrow(), ServiceOptions{});
  CallContext admin = f.Call(Role::kAdmin);
  auto intact = claims.VerifyAuditLog(admin, "");
  ASSERT_TRUE(intact.ok()) << intact.status().ToString();
  EXPECT_TRUE(intact->ok);
  EXPECT_GE(intact->entries_checked, 4);  // the fixture's key + 3 tokens
  EXPECT_EQ(LastAuditRpc(f.escrow()), "VerifyAuditLog");

  // Edit entry 2 behind the escrow's back, through a second connection.
  {
    auto db = storage::Database::Open(f.dir() + "/escrow/escrow.db");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    ASSERT_TRUE(db->Exec("UPDATE audit_log SET caller = 'mallory' WHERE seq = 2").ok());
  }
  auto broken = claims.VerifyAuditLog(admin, "");
  ASSERT_TRUE(broken.ok()) << broken.status().ToString();
  EXPECT_FALSE(broken->ok);
  EXPECT_EQ(broken->first_bad_seq, 2);
  EXPECT_FALSE(broken->reason.empty());
}

}  // namespace
}  // namespace pointmark::server
