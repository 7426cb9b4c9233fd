#include "storage/audit_log.h"

#include <gtest/gtest.h>

#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::TempDir;

class AuditLogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    escrow_ = testing::OpenEscrow(dir_.path(), clock_);
    // Entry 1 is the escrow's genesis; entries 2..50 are Record(seq), in one
    // transaction (each commit is an fsync).
    PM_ASSERT_OK(escrow_->WithTransaction([](Tx& tx) -> Status {
      for (int i = 2; i <= 50; ++i) PM_RETURN_IF_ERROR(tx.audit().Append(Record(i)).status());
      return Status::Ok();
    }));
  }
  static AuditRecord Record(int i) {
    return {"tok_" + std::to_string(i % 3), "Rpc" + std::to_string(i), "obj" + std::to_string(i),
            "OK"};
  }
  void Append(int i) { PM_ASSERT_OK(escrow_->AppendAudit(Record(i))); }
  AuditVerification Verify() {
    Result<AuditVerification> v = escrow_->VerifyAuditLog();
    EXPECT_TRUE(v.ok()) << v.status().ToString();
    return v.ok() ? *v : AuditVerification{};
  }
  // The attacker: direct SQL on the file through another connection.
  void Tamper(const std::string& sql) {
    Result<Database> db = Database::Open(escrow_->database_path());
    ASSERT_TRUE(db.ok());
    PM_ASSERT_OK(db->Exec(sql));
  }

  TempDir dir_;
  FakeClock clock_;
  std::unique_ptr<Escrow> escrow_;
};

TEST_F(AuditLogTest, IntactChainVerifies) {
  AuditVerification v = Verify();
  EXPECT_TRUE(v.ok) << v.reason;
  EXPECT_EQ(v.entries_checked, 50);
  EXPECT_EQ(v.first_bad_seq, 0);
}

TEST_F(AuditLogTest, NewEscrowHoldsItsGenesisEntry) {
  TempDir other;
  auto e = testing::OpenEscrow(other.path(), clock_);
  Result<AuditVerification> v = e->VerifyAuditLog();
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->ok) << v->reason;
  EXPECT_EQ(v->entries_checked, 1);
  EXPECT_EQ(v->head.seq, 1);
  Result<Page<AuditEntry>> page = Internal("unset");
  PM_ASSERT_OK(e->WithReadTransaction([&](Tx& tx) {
    page = tx.audit().List({});
    return page.status();
  }));
  ASSERT_EQ(page->items.size(), 1u);
  EXPECT_EQ(page->items[0].rpc, "Genesis");
  EXPECT_EQ(page->items[0].entry_hash, v->head.hash);
  // Reopening an existing escrow writes no second genesis.
  e.reset();
  e = testing::OpenEscrow(other.path(), clock_);
  EXPECT_EQ(e->VerifyAuditLog()->entries_checked, 1);
  StatusCode inner = StatusCode::kOk;
  EXPECT_FALSE(e->WithTransaction([&](Tx& tx) -> Status {
                  inner = tx.audit().AppendGenesis({"c", "Genesis", "", "OK"}).status().code();
                  return Status::Ok();
                }).ok());  // a failed append rolls the transaction back
  EXPECT_EQ(inner, StatusCode::kFailedPrecondition);
}

TEST_F(AuditLogTest, ListPagesInOrderWithChainedHashes) {
  std::vector<AuditEntry> all;
  ListAuditOptions o;
  o.page_size = 7;
  do {
    Result<Page<AuditEntry>> page = Internal("unset");
    PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) {
      page = tx.audit().List(o);
      return page.status();
    }));
    all.insert(all.end(), page->items.begin(), page->items.end());
    o.page_token = page->next_page_token;
  } while (!o.page_token.empty());
  ASSERT_EQ(all.size(), 50u);
  EXPECT_EQ(all[0].prev_hash, std::string(32, '\0'));
  EXPECT_EQ(all[0].rpc, "Genesis");
  for (size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(all[i].seq, static_cast<int64_t>(i + 1));
    if (i > 0) {
      EXPECT_EQ(all[i].rpc, "Rpc" + std::to_string(i + 1));
    }
    if (i > 0) {
      EXPECT_EQ(all[i].prev_hash, all[i - 1].entry_hash);
    }
  }
}

TEST_F(AuditLogTest, DetectsAnEditOfEveryField) {
  const std::pair<const char*, const char*> edits[] = {
      {"time_us", "time_us + 1"},     {"caller", "'tok_evil'"}, {"rpc", "'Nothing'"},
      {"object", "'other'"},          {"result", "'DENIED'"},   {"prev_hash", "zeroblob(32)"},
      {"entry_hash", "zeroblob(32)"}, {"mac", "zeroblob(32)"}};
  for (const auto& [column, value] : edits) {
    SCOPED_TRACE(column);
    TempDir dir;
    auto e = testing::OpenEscrow(dir.path(), clock_);
    PM_ASSERT_OK(e->WithTransaction([](Tx& tx) -> Status {
      for (int i = 0; i < 10; ++i) {
        PM_RETURN_IF_ERROR(tx.audit().Append({"c", "r", std::to_string(i), "OK"}).status());
      }
      return Status::Ok();
    }));
    {
      Database db = *Database::Open(e->database_path());
      PM_ASSERT_OK(db.Exec(std::string("UPDATE audit_log SET ") + column + " = " + value +
                           " WHERE seq = 6"));
    }
    Result<AuditVerification> v = e->VerifyAuditLog();
    ASSERT_TRUE(v.ok());
    EXPECT_FALSE(v->ok);
    EXPECT_EQ(v->first_bad_seq, 6) << v->reason;
    EXPECT_FALSE(v->reason.empty());
  }
}

// Recomputing entry_hash after an edit does not help without the MAC key.
TEST_F(AuditLogTest, DetectsRehashedEditByMac) {
  // SQLite has no SHA-256; emulate a careful attacker by recomputing in C++.
  Database db = *Database::Open(escrow_->database_path());
  Statement st = *db.Prepare("SELECT prev_hash, time_us FROM audit_log WHERE seq = 50");
  ASSERT_TRUE(*st.Step());
  AuditRecord forged{"tok_evil", "Rpc50", "obj50", "OK"};
  std::string enc = "pointmark.audit.v1";
  auto put64 = [&](uint64_t v) {
    for (int i = 7; i >= 0; --i) enc.push_back(char((v >> (8 * i)) & 0xff));
  };
  auto put32 = [&](uint32_t v) {
    for (int i = 3; i >= 0; --i) enc.push_back(char((v >> (8 * i)) & 0xff));
  };
  put64(50);
  put64(static_cast<uint64_t>(st.ColumnInt64(1)));
  for (const std::string* f : {&forged.caller, &forged.rpc, &forged.object, &forged.result}) {
    put32(static_cast<uint32_t>(f->size()));
    enc += *f;
  }
  const std::string hash = Sha256(st.ColumnBlob(0) + enc);
  st = *db.Prepare("UPDATE audit_log SET caller = ?1, entry_hash = ?2 WHERE seq = 50");
  st.Bind(1, forged.caller).BindBlob(2, hash);
  PM_ASSERT_OK(st.Run());
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 50);
  EXPECT_NE(v.reason.find("mac"), std::string::npos) << v.reason;
}

TEST_F(AuditLogTest, DetectsDeletedMiddleEntry) {
  Tamper("DELETE FROM audit_log WHERE seq = 20");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 20) << v.reason;
}

TEST_F(AuditLogTest, DetectsDeletedLastEntries) {
  Tamper("DELETE FROM audit_log WHERE seq = 50");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 50) << v.reason;
  Tamper("DELETE FROM audit_log WHERE seq >= 45");
  v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 45) << v.reason;
}

TEST_F(AuditLogTest, TailDeletionStaysVisibleAfterFurtherAppends) {
  Tamper("DELETE FROM audit_log WHERE seq = 50");
  Append(51);  // chains from the keyed head, so it does not paper over the gap
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 50) << v.reason;
}

// Issue 14, finding 4: deleting every row and the head made the log verify as
// "ok: 0 entries", and the next append started a fresh, valid-looking chain.
TEST_F(AuditLogTest, RegressionEmptiedLogWithItsHeadIsDetected) {
  Tamper("DELETE FROM audit_log; DELETE FROM meta WHERE key = 'audit_head'");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 1) << v.reason;
  EXPECT_NE(v.reason.find("head record is missing"), std::string::npos) << v.reason;
  const Status append = escrow_->AppendAudit({"c", "r", "o", "OK"});
  EXPECT_EQ(append.code(), StatusCode::kDataLoss) << append.ToString();
  EXPECT_FALSE(Verify().ok);
}

// Issue 14, finding 4: restoring an older copy of the whole escrow was
// undetectable. An anchor kept from a later head exposes it.
TEST_F(AuditLogTest, RegressionRollbackIsDetectedAgainstAnAnchor) {
  const std::string old_copy = dir_.Sub("old.db");
  {
    Database db = *Database::Open(escrow_->database_path());
    PM_ASSERT_OK(db.Exec("VACUUM INTO '" + old_copy + "'"));
  }
  for (int i = 51; i <= 55; ++i) Append(i);
  const AuditVerification later = Verify();
  ASSERT_TRUE(later.ok) << later.reason;
  ASSERT_EQ(later.head.seq, 55);
  const AuditHead anchor = *ParseAuditAnchor(FormatAuditAnchor(later.head));
  EXPECT_EQ(anchor.hash, later.head.hash);
  EXPECT_TRUE(escrow_->VerifyAuditLog(anchor)->ok);

  // The rollback: every row of the older copy replaces the current ones.
  Tamper("ATTACH '" + old_copy +
         "' AS old; DELETE FROM audit_log; DELETE FROM meta;"
         "INSERT INTO audit_log SELECT * FROM old.audit_log;"
         "INSERT INTO meta SELECT * FROM old.meta;");
  EXPECT_TRUE(Verify().ok) << "the older copy is self-consistent";
  AuditVerification v = *escrow_->VerifyAuditLog(anchor);
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 51);
  EXPECT_NE(v.reason.find("rolled back"), std::string::npos) << v.reason;

  // An anchor whose hash is not the log's entry at that seq: a rewrite.
  AuditHead forged = anchor;
  forged.seq = 40;
  v = *escrow_->VerifyAuditLog(forged);
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 40) << v.reason;
}

TEST(AuditAnchorTest, ParsesAndNamesTheRule) {
  const AuditHead head{7, std::string(32, '\x5a')};
  const std::string text = FormatAuditAnchor(head);
  std::string hex;
  for (int i = 0; i < 32; ++i) hex += "5a";
  EXPECT_EQ(text, "7:" + hex);
  EXPECT_EQ(ParseAuditAnchor(text)->seq, 7);
  EXPECT_EQ(ParseAuditAnchor(text)->hash, head.hash);
  for (const char* bad : {"", "7", ":abc",
                          "0:"
                          "5a5a",
                          "x:5a", "7:zz", "-1:00"}) {
    SCOPED_TRACE(bad);
    const Status s = ParseAuditAnchor(bad).status();
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find("SEQ:HASH"), std::string::npos) << s.message();
  }
  EXPECT_FALSE(ParseAuditAnchor("0:" + std::string(64, 'a')).ok());
  EXPECT_FALSE(ParseAuditAnchor("3:" + std::string(63, 'a')).ok());
}

TEST_F(AuditLogTest, DetectsDeletedEverythingAndDeletedHead) {
  Tamper("DELETE FROM audit_log");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 1) << v.reason;

  TempDir other;
  auto e = testing::OpenEscrow(other.path(), clock_);
  PM_ASSERT_OK(e->AppendAudit({"c", "r", "o", "OK"}));
  {
    Database db = *Database::Open(e->database_path());
    PM_ASSERT_OK(db.Exec("DELETE FROM meta WHERE key = 'audit_head'"));
  }
  EXPECT_FALSE(e->VerifyAuditLog()->ok);
}

TEST_F(AuditLogTest, DetectsForgedHead) {
  Tamper("UPDATE meta SET value = substr(value, 1, 40) || zeroblob(32) WHERE key = 'audit_head'");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_NE(v.reason.find("head"), std::string::npos) << v.reason;
  // Appends refuse to chain from a forged head (fail closed).
  EXPECT_FALSE(escrow_->AppendAudit({"c", "r", "o", "OK"}).ok());
}

TEST_F(AuditLogTest, DetectsReorderedRows) {
  // Swap the contents of rows 10 and 11, keeping their seq numbers.
  Tamper(
      "CREATE TEMP TABLE s AS SELECT * FROM audit_log WHERE seq IN (10, 11);"
      "UPDATE audit_log SET (time_us, caller, rpc, object, result, prev_hash, entry_hash, mac) = "
      "(SELECT time_us, caller, rpc, object, result, prev_hash, entry_hash, mac FROM s "
      " WHERE s.seq = 21 - audit_log.seq) WHERE seq IN (10, 11)");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 10) << v.reason;
}

TEST_F(AuditLogTest, DetectsRenumberedRows) {
  // Swap seq numbers 30 and 31 (rows move, contents intact).
  Tamper(
      "UPDATE audit_log SET seq = -1 WHERE seq = 30;"
      "UPDATE audit_log SET seq = 30 WHERE seq = 31;"
      "UPDATE audit_log SET seq = 31 WHERE seq = -1");
  AuditVerification v = Verify();
  EXPECT_FALSE(v.ok);
  EXPECT_EQ(v.first_bad_seq, 30) << v.reason;
}

TEST_F(AuditLogTest, ADifferentMasterKeyCannotVerify) {
  // Same chain, verified with the wrong audit key: every MAC fails at seq 1.
  Database db = *Database::Open(escrow_->database_path());
  Clock clock = clock_.AsClock();
  AuditLog wrong(&db, &clock, std::string(32, 'w'));
  Result<AuditVerification> v = wrong.Verify();
  ASSERT_TRUE(v.ok());
  EXPECT_FALSE(v->ok);
  EXPECT_EQ(v->first_bad_seq, 1);
}

}  // namespace
}  // namespace pointmark::storage
