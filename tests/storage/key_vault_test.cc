#include "storage/key_vault.h"

#include <gtest/gtest.h>

#include "storage/crypto.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::TempDir;

class KeyVaultTest : public ::testing::Test {
 protected:
  void SetUp() override { escrow_ = testing::OpenEscrow(dir_.path(), clock_); }

  // Runs `fn` in a write transaction with one audit entry.
  Status Write(const std::function<Status(Tx&)>& fn) {
    return escrow_->WithTransaction([&](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(fn(tx));
      return tx.audit().Append({"test", "KeyOp", "", "OK"}).status();
    });
  }
  Result<KeyMaterial> Material(const std::string& name, int64_t version) {
    Result<KeyMaterial> out = Internal("unset");
    PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](Tx& tx) {
      out = tx.keys().GetKeyMaterial(name, version);
      return Status::Ok();
    }));
    return out;
  }

  TempDir dir_;
  FakeClock clock_;
  std::unique_ptr<Escrow> escrow_;
};

TEST_F(KeyVaultTest, CreateRotateListDisableEnable) {
  PM_ASSERT_OK(Write([](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(KeyVersionInfo v1, tx.keys().Create("brand"));
    EXPECT_EQ(v1.version, 1);
    EXPECT_TRUE(v1.primary);
    EXPECT_EQ(tx.keys().Create("brand").status().code(), StatusCode::kAlreadyExists);
    PM_ASSIGN_OR_RETURN(KeyVersionInfo v2, tx.keys().Rotate("brand"));
    EXPECT_EQ(v2.version, 2);
    PM_ASSIGN_OR_RETURN(KeyVersionInfo v3, tx.keys().Rotate("brand"));
    EXPECT_EQ(v3.version, 3);
    EXPECT_GT(v3.created_at_us, v1.created_at_us);
    return tx.keys().Create("another").status();
  }));
  PM_ASSERT_OK(escrow_->WithReadTransaction([](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<KeyVersionInfo> brand, tx.keys().List("brand"));
    EXPECT_EQ(brand.size(), 3u);
    for (const KeyVersionInfo& k : brand) {
      EXPECT_EQ(k.primary, k.version == 3) << k.version;
      EXPECT_EQ(k.state, KeyState::kActive);
    }
    PM_ASSIGN_OR_RETURN(std::vector<KeyVersionInfo> all, tx.keys().List());
    EXPECT_EQ(all.size(), 4u);
    if (!all.empty()) {
      EXPECT_EQ(all[0].name, "another");
    }
    EXPECT_EQ(tx.keys().List("nope").status().code(), StatusCode::kNotFound);
    EXPECT_EQ(tx.keys().Rotate("nope").status().code(), StatusCode::kNotFound);
    PM_ASSIGN_OR_RETURN(KeyMaterial primary, tx.keys().GetPrimaryKeyMaterial("brand"));
    EXPECT_EQ(primary.version, 3);
    EXPECT_EQ(primary.secret.size(), 32u);
    return Status::Ok();
  }));

  // Distinct random material per version; old versions stay readable.
  Result<KeyMaterial> m1 = Material("brand", 1), m2 = Material("brand", 2);
  ASSERT_TRUE(m1.ok() && m2.ok()) << m1.status().ToString();
  EXPECT_NE(m1->secret, m2->secret);

  PM_ASSERT_OK(Write([](Tx& tx) -> Status {
    EXPECT_EQ(tx.keys().Disable("brand", 3).status().code(), StatusCode::kFailedPrecondition);
    PM_ASSIGN_OR_RETURN(KeyVersionInfo d, tx.keys().Disable("brand", 1));
    EXPECT_EQ(d.state, KeyState::kDisabled);
    EXPECT_EQ(tx.keys().Disable("brand", 9).status().code(), StatusCode::kNotFound);
    return tx.keys().Disable("brand", 1).status();  // idempotent
  }));
  EXPECT_EQ(Material("brand", 1).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Material("brand", 2).ok());

  PM_ASSERT_OK(Write([](Tx& tx) { return tx.keys().Enable("brand", 1).status(); }));
  Result<KeyMaterial> again = Material("brand", 1);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->secret, m1->secret);
}

TEST_F(KeyVaultTest, RejectsBadNames) {
  PM_ASSERT_OK(escrow_->WithReadTransaction([](Tx& tx) {
    for (const char* bad : {"", "Upper", "-lead", "has space", "slash/"}) {
      EXPECT_EQ(tx.keys().Create(bad).status().code(), StatusCode::kInvalidArgument) << bad;
    }
    EXPECT_EQ(tx.keys().Create(std::string(65, 'a')).status().code(), StatusCode::kInvalidArgument);
    return Status::Ok();
  }));
}

// The AAD binds a ciphertext to its row: copying one row's sealed key into
// another row makes both decryptions of that row fail.
TEST_F(KeyVaultTest, SwappedCiphertextsFailToDecrypt) {
  PM_ASSERT_OK(Write([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("a").status());
    PM_RETURN_IF_ERROR(tx.keys().Rotate("a").status());
    return tx.keys().Create("b").status();
  }));
  ASSERT_TRUE(Material("a", 1).ok());
  // The attacker edits the file directly (a second connection, no audit).
  {
    Database db = *Database::Open(escrow_->database_path());
    PM_ASSERT_OK(db.Exec(
        "UPDATE key_versions SET sealed = (SELECT sealed FROM key_versions WHERE name = 'b') "
        "WHERE name = 'a' AND version = 1;"
        "UPDATE key_versions SET sealed = (SELECT sealed FROM key_versions "
        "WHERE name = 'a' AND version = 2) WHERE name = 'b'"));
  }
  EXPECT_EQ(Material("a", 1).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(Material("b", 1).status().code(), StatusCode::kDataLoss);
  EXPECT_TRUE(Material("a", 2).ok());
}

TEST_F(KeyVaultTest, NoPlaintextKeyInDatabaseFiles) {
  PM_ASSERT_OK(Write([](Tx& tx) -> Status {
    for (int i = 0; i < 5; ++i)
      PM_RETURN_IF_ERROR(tx.keys().Create("k" + std::to_string(i)).status());
    return tx.keys().Rotate("k0").status();
  }));
  std::vector<std::string> secrets;
  std::string sealed_sample;
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<KeyVersionInfo> all, tx.keys().List());
    for (const KeyVersionInfo& k : all) {
      PM_ASSIGN_OR_RETURN(KeyMaterial m, tx.keys().GetKeyMaterial(k.name, k.version));
      secrets.push_back(m.secret);
    }
    PM_ASSIGN_OR_RETURN(sealed_sample,
                        tx.db().QueryText("SELECT sealed FROM key_versions LIMIT 1"));
    return Status::Ok();
  }));
  ASSERT_EQ(secrets.size(), 6u);
  const std::string files = testing::DatabaseBytes(escrow_->database_path());
  // Positive control: the search does see what the database stores.
  ASSERT_NE(files.find(sealed_sample), std::string::npos);
  for (const std::string& s : secrets) {
    EXPECT_EQ(files.find(s), std::string::npos);
    EXPECT_EQ(files.find(HexEncode(s)), std::string::npos);
    EXPECT_EQ(files.find(s.substr(0, 12)), std::string::npos);
  }
}

TEST_F(KeyVaultTest, WrongMasterKeyIsRefusedAtOpen) {
  PM_ASSERT_OK(Write([](Tx& tx) { return tx.keys().Create("a").status(); }));
  escrow_.reset();
  EscrowOptions o;
  o.data_dir = dir_.path();
  Result<std::unique_ptr<Escrow>> wrong = Escrow::Open(o, testing::TestMasterKey('x'));
  EXPECT_EQ(wrong.status().code(), StatusCode::kFailedPrecondition);
  Result<std::unique_ptr<Escrow>> right = Escrow::Open(o, testing::TestMasterKey());
  ASSERT_TRUE(right.ok()) << right.status().ToString();
}

}  // namespace
}  // namespace pointmark::storage
