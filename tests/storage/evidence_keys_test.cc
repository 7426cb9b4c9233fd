#include "storage/evidence_keys.h"

#include <gtest/gtest.h>

#include "evidence/ed25519.h"
#include "storage/schema.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::FakeHash;
using testing::TempDir;

std::vector<EvidenceKeyInfo> ListKeys(Escrow& escrow) {
  std::vector<EvidenceKeyInfo> keys;
  EXPECT_TRUE(escrow
                  .WithReadTransaction([&](Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(keys, tx.evidence_keys().List());
                    return Status::Ok();
                  })
                  .ok());
  return keys;
}

Result<EvidenceSigningKey> Signer(Escrow& escrow) {
  Result<EvidenceSigningKey> out = Internal("unset");
  Status s = escrow.WithReadTransaction([&](Tx& tx) -> Status {
    out = tx.evidence_keys().Signer();
    return Status::Ok();
  });
  if (!s.ok()) return s;
  return out;
}

int64_t AuditedCreations(Escrow& escrow) {
  int64_t n = 0;
  EXPECT_TRUE(escrow
                  .WithReadTransaction([&](Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(n, tx.db().QueryInt64("SELECT COUNT(*) FROM audit_log "
                                                              "WHERE rpc = 'CreateEvidenceKey'"));
                    return Status::Ok();
                  })
                  .ok());
  return n;
}

// Escrow::EnsureEvidenceKey makes version 1 once, audited, and its seed signs
// what its public key checks.
TEST(EvidenceKeysTest, EnsureMakesOneAuditedFirstVersionThatSigns) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  ASSERT_NE(escrow, nullptr);
  EXPECT_TRUE(ListKeys(*escrow).empty());
  EXPECT_EQ(Signer(*escrow).status().code(), StatusCode::kNotFound);
  Result<bool> made = escrow->EnsureEvidenceKey("init");
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  EXPECT_TRUE(*made);
  std::vector<EvidenceKeyInfo> keys = ListKeys(*escrow);
  ASSERT_EQ(keys.size(), 1u);
  EXPECT_EQ(keys[0].version, 1);
  EXPECT_TRUE(keys[0].primary);
  EXPECT_EQ(keys[0].public_key.size(), 32u);
  EXPECT_EQ(AuditedCreations(*escrow), 1);
  Result<EvidenceSigningKey> signer = Signer(*escrow);
  ASSERT_TRUE(signer.ok()) << signer.status().ToString();
  Result<std::string> sig = evidence::Ed25519Sign(signer->seed, "claim");
  ASSERT_TRUE(sig.ok());
  EXPECT_TRUE(evidence::Ed25519Verify(keys[0].public_key, "claim", *sig));
  // Reopening and ensuring again makes no second key.
  escrow.reset();
  escrow = testing::OpenEscrow(dir.path(), clock);
  EXPECT_FALSE(*escrow->EnsureEvidenceKey("serve"));
  EXPECT_EQ(ListKeys(*escrow).size(), 1u);
  EXPECT_EQ(AuditedCreations(*escrow), 1);
}

TEST(EvidenceKeysTest, RotationSignsWithTheNewVersionAndKeepsTheOldPublicKey) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  ASSERT_TRUE(escrow->EnsureEvidenceKey("init").ok());
  const std::string v1 = ListKeys(*escrow)[0].public_key;
  PM_ASSERT_OK(escrow->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.evidence_keys().Rotate().status());
    return tx.audit().Append({"admin", "RotateEvidenceKey", "evidence:2", "OK"}).status();
  }));
  std::vector<EvidenceKeyInfo> keys = ListKeys(*escrow);
  ASSERT_EQ(keys.size(), 2u);
  EXPECT_EQ(keys[0].public_key, v1);
  EXPECT_FALSE(keys[0].primary);
  EXPECT_TRUE(keys[1].primary);
  EXPECT_NE(keys[1].public_key, v1);
  Result<EvidenceSigningKey> signer = Signer(*escrow);
  ASSERT_TRUE(signer.ok());
  EXPECT_EQ(signer->version, 2);
  const std::string sig = *evidence::Ed25519Sign(signer->seed, "claim");
  EXPECT_TRUE(evidence::Ed25519Verify(keys[1].public_key, "claim", sig));
  EXPECT_FALSE(evidence::Ed25519Verify(v1, "claim", sig));
}

// The seed is bound to its row: moved next to another public key it does not
// open, so a swapped row cannot sign in another key's name.
TEST(EvidenceKeysTest, ASealedSeedMovedToAnotherVersionDoesNotOpen) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  ASSERT_TRUE(escrow->EnsureEvidenceKey("init").ok());
  PM_ASSERT_OK(escrow->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.evidence_keys().Rotate().status());
    PM_RETURN_IF_ERROR(tx.db().Exec(
        "UPDATE evidence_keys SET sealed = (SELECT sealed FROM evidence_keys WHERE version = 1) "
        "WHERE version = 2"));
    return tx.audit().Append({"test", "Tamper", "evidence:2", "OK"}).status();
  }));
  Result<EvidenceSigningKey> signer = Signer(*escrow);
  EXPECT_EQ(signer.status().code(), StatusCode::kDataLoss) << signer.status().ToString();
}

TEST(EvidenceKeysTest, AClaimIsSignedOnceAndReadsBackItsEvidence) {
  TempDir dir;
  FakeClock clock;
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  ASSERT_TRUE(escrow->EnsureEvidenceKey("init").ok());
  std::string claim_id;
  PM_ASSERT_OK(escrow->WithTransaction([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("brand").status());
    NewAsset a;
    a.input_format = "ply";
    a.input_sha256 = FakeHash(1);
    a.original_blob = a.marked_blob = a.record_blob = FakeHash(2);
    a.key_name = "brand";
    a.key_version = 1;
    PM_ASSIGN_OR_RETURN(CreateAssetResult asset, tx.assets().Create(a));
    NewClaim c;
    c.asset_id = asset.asset.id;
    c.caller = "tok_legal";
    c.suspect_sha256 = FakeHash(3);
    PM_ASSIGN_OR_RETURN(Claim claim, tx.claims().Record(c));
    claim_id = claim.id;
    PM_RETURN_IF_ERROR(
        tx.claims().AttachEvidence(claim.id, {"{\"a\":1}", std::string(64, 's'), 1}));
    EXPECT_EQ(tx.claims().AttachEvidence(claim.id, {"{\"a\":2}", std::string(64, 't'), 1}).code(),
              StatusCode::kFailedPrecondition);
    EXPECT_EQ(
        tx.claims().AttachEvidence("clm_0000000000000000", {"{}", std::string(64, 's'), 1}).code(),
        StatusCode::kNotFound);
    return tx.audit().Append({"tok_legal", "Verify", claim.id, "OK"}).status();
  }));
  PM_ASSERT_OK(escrow->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(Claim claim, tx.claims().Get(claim_id));
    EXPECT_TRUE(claim.evidence.has_value());
    if (claim.evidence.has_value()) {
      EXPECT_EQ(claim.evidence->payload, "{\"a\":1}");
      EXPECT_EQ(claim.evidence->signature, std::string(64, 's'));
      EXPECT_EQ(claim.evidence->key_version, 1);
    }
    return Status::Ok();
  }));
}

// An escrow of schema v3, made before claims were signed, migrates to v4 at
// open, and the server's start gives it its first evidence key.
TEST(EvidenceKeysTest, AnEscrowOfSchemaV3GetsItsEvidenceKeyAtMigration) {
  TempDir dir;
  FakeClock clock;
  {
    // What an older server left: the tables of schema v3, no evidence key.
    Database db = *Database::Open(dir.path() + "/escrow.db");
    PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations().first(3)));
  }
  auto escrow = testing::OpenEscrow(dir.path(), clock);
  ASSERT_NE(escrow, nullptr);
  PM_ASSERT_OK(escrow->WithReadTransaction([](Tx& tx) -> Status {
    EXPECT_EQ(*tx.db().QueryInt64("PRAGMA user_version"), EscrowSchemaVersion());
    return Status::Ok();
  }));
  EXPECT_TRUE(*escrow->EnsureEvidenceKey("serve"));
  EXPECT_EQ(ListKeys(*escrow).size(), 1u);
  EXPECT_TRUE(escrow->VerifyAuditLog()->ok);
}

}  // namespace
}  // namespace pointmark::storage
