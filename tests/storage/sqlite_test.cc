#include "storage/database.h"

#include <gtest/gtest.h>

#include "storage/asset_store.h"
#include "storage/schema.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::TempDir;

TEST(SqliteTest, OpenSetsPragmas) {
  TempDir dir;
  Result<Database> db = Database::Open(dir.Sub("a.db"), {.busy_timeout_ms = 1234});
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  EXPECT_EQ(*db->QueryText("PRAGMA journal_mode"), "wal");
  EXPECT_EQ(*db->QueryInt64("PRAGMA foreign_keys"), 1);
  EXPECT_EQ(*db->QueryInt64("PRAGMA synchronous"), 2);  // FULL
  EXPECT_EQ(*db->QueryInt64("PRAGMA busy_timeout"), 1234);
}

TEST(SqliteTest, ErrorsCarrySqliteMessageAndMapCodes) {
  TempDir dir;
  Database db = *Database::Open(dir.Sub("a.db"));
  PM_ASSERT_OK(
      db.Exec("CREATE TABLE p (id INTEGER PRIMARY KEY, u TEXT UNIQUE);"
              "CREATE TABLE c (pid INTEGER NOT NULL REFERENCES p (id))"));
  Status bad_sql = db.Exec("SELEKT 1");
  EXPECT_EQ(bad_sql.code(), StatusCode::kInternal);
  EXPECT_NE(bad_sql.message().find("syntax error"), std::string::npos) << bad_sql.message();

  PM_ASSERT_OK(db.Exec("INSERT INTO p (id, u) VALUES (1, 'x')"));
  Status dup = db.Exec("INSERT INTO p (id, u) VALUES (2, 'x')");
  EXPECT_EQ(dup.code(), StatusCode::kAlreadyExists);
  EXPECT_NE(dup.message().find("UNIQUE constraint failed: p.u"), std::string::npos)
      << dup.message();
  EXPECT_EQ(db.Exec("INSERT INTO c (pid) VALUES (7)").code(), StatusCode::kFailedPrecondition);

  EXPECT_EQ(db.Prepare("SELECT * FROM nope").status().code(), StatusCode::kInternal);
}

TEST(SqliteTest, StatementBindsAndReadsEveryType) {
  TempDir dir;
  Database db = *Database::Open(dir.Sub("a.db"));
  PM_ASSERT_OK(db.Exec("CREATE TABLE t (i INTEGER, d REAL, s TEXT, b BLOB, n TEXT)"));
  Result<Statement> ins = db.Prepare("INSERT INTO t VALUES (?1, ?2, ?3, ?4, ?5)");
  ASSERT_TRUE(ins.ok());
  const std::string blob("\0\1\2\xff", 4);
  ins->Bind(1, int64_t{-5})
      .Bind(2, 2.5)
      .Bind(3, "text")
      .BindBlob(4, blob)
      .Bind(5, std::optional<std::string>());
  PM_ASSERT_OK(ins->Run());
  ins->Reset();
  ins->Bind(1, 1).Bind(2, 0.0).Bind(3, "").BindBlob(4, "").Bind(5, std::optional<std::string>("v"));
  PM_ASSERT_OK(ins->Run());

  Statement sel = *db.Prepare("SELECT i, d, s, b, n, typeof(b) FROM t ORDER BY rowid");
  ASSERT_TRUE(*sel.Step());
  EXPECT_EQ(sel.ColumnInt64(0), -5);
  EXPECT_EQ(sel.ColumnDouble(1), 2.5);
  EXPECT_EQ(sel.ColumnText(2), "text");
  EXPECT_EQ(sel.ColumnBlob(3), blob);
  EXPECT_FALSE(sel.ColumnOptionalText(4).has_value());
  ASSERT_TRUE(*sel.Step());
  EXPECT_EQ(sel.ColumnText(5), "blob");  // an empty blob is a BLOB, not NULL
  EXPECT_EQ(sel.ColumnOptionalText(4), std::optional<std::string>("v"));
  EXPECT_FALSE(*sel.Step());

  // A bind error (index out of range) surfaces at Step.
  Statement bad = *db.Prepare("SELECT ?1");
  bad.Bind(5, 1);
  EXPECT_FALSE(bad.Step().ok());
}

TEST(SqliteTest, TransactionRollsBackUnlessCommitted) {
  TempDir dir;
  Database db = *Database::Open(dir.Sub("a.db"));
  PM_ASSERT_OK(db.Exec("CREATE TABLE t (x INTEGER)"));
  {
    Transaction tx = *Transaction::Begin(db, Transaction::Mode::kImmediate);
    EXPECT_TRUE(db.in_transaction());
    PM_ASSERT_OK(db.Exec("INSERT INTO t VALUES (1)"));
  }
  EXPECT_FALSE(db.in_transaction());
  EXPECT_EQ(*db.QueryInt64("SELECT COUNT(*) FROM t"), 0);
  {
    Transaction tx = *Transaction::Begin(db, Transaction::Mode::kImmediate);
    PM_ASSERT_OK(db.Exec("INSERT INTO t VALUES (1)"));
    PM_ASSERT_OK(tx.Commit());
    EXPECT_FALSE(tx.Commit().ok());
  }
  EXPECT_EQ(*db.QueryInt64("SELECT COUNT(*) FROM t"), 1);
}

TEST(SqliteTest, ImmediateTransactionExcludesSecondWriter) {
  TempDir dir;
  Database a = *Database::Open(dir.Sub("a.db"));
  Database b = *Database::Open(dir.Sub("a.db"), {.busy_timeout_ms = 10});
  Transaction ta = *Transaction::Begin(a, Transaction::Mode::kImmediate);
  Result<Transaction> tb = Transaction::Begin(b, Transaction::Mode::kImmediate);
  EXPECT_EQ(tb.status().code(), StatusCode::kUnavailable);
  // Readers are not blocked in WAL mode.
  EXPECT_TRUE(Transaction::Begin(b, Transaction::Mode::kDeferred).ok());
}

TEST(SchemaTest, MigratesFromEmptyAndReopeningIsIdempotent) {
  TempDir dir;
  const std::string path = dir.Sub("e.db");
  {
    Database db = *Database::Open(path);
    EXPECT_EQ(*db.QueryInt64("PRAGMA user_version"), 0);
    PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations()));
    EXPECT_EQ(*db.QueryInt64("PRAGMA user_version"), EscrowSchemaVersion());
    for (const char* table : {"meta", "key_versions", "tokens", "assets", "asset_patch_cache",
                              "claims", "audit_log", "asset_derived"}) {
      Statement st =
          *db.Prepare("SELECT COUNT(*) FROM sqlite_master WHERE type = 'table' AND name = ?1");
      st.Bind(1, table);
      ASSERT_TRUE(*st.Step());
      EXPECT_EQ(st.ColumnInt64(0), 1) << table;
    }
    PM_ASSERT_OK(db.Exec("INSERT INTO meta (key, value) VALUES ('probe', 'x')"));
  }
  Database db = *Database::Open(path);
  const int64_t objects = *db.QueryInt64("SELECT COUNT(*) FROM sqlite_master");
  PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations()));
  PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations()));
  EXPECT_EQ(*db.QueryInt64("SELECT COUNT(*) FROM sqlite_master"), objects);
  EXPECT_EQ(*db.QueryText("SELECT value FROM meta WHERE key = 'probe'"), "x");
}

// Issue 12: an escrow made at schema v2 (assets without copy nonces) is
// migrated to v3 in place, and its assets read back unchanged, without a
// nonce (their records keep the paper's mark), and are found as copies of
// their original.
TEST(SchemaTest, AssetsOfSchemaV2KeepReadingAfterTheCopyNonceMigration) {
  TempDir dir;
  const std::string path = dir.Sub("v2.db");
  const std::string hash(64, 'c');
  {
    Database db = *Database::Open(path);
    PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations().first(2)));
    ASSERT_EQ(*db.QueryInt64("PRAGMA user_version"), 2);
    PM_ASSERT_OK(db.Exec(
        "INSERT INTO key_versions (name, version, state, is_primary, created_at_us, sealed) "
        "VALUES ('default', 1, 'active', 1, 1, x'00')"));
    PM_ASSERT_OK(db.Exec(
        "INSERT INTO assets (id, external_id, name, recipient, input_format, input_sha256, "
        "original_blob, marked_blob, record_blob, key_name, key_version, params_json, "
        "distortion_json, point_count, created_at_us) VALUES ('ast_00000000000000aa', NULL, "
        "'old.ply', 'alice', 'ply', '" +
        hash + "', '" + hash + "', '" + hash + "', '" + hash +
        "', 'default', 1, '{}', '{}', 10, 5)"));
  }
  Database db = *Database::Open(path);
  PM_ASSERT_OK(ApplyMigrations(db, EscrowMigrations()));
  EXPECT_EQ(*db.QueryInt64("PRAGMA user_version"), EscrowSchemaVersion());
  testing::FakeClock clock;
  const Clock now = clock.AsClock();
  AssetStore assets(&db, &now);
  Result<Asset> old = assets.Get("ast_00000000000000aa");
  ASSERT_TRUE(old.ok()) << old.status().ToString();
  EXPECT_EQ(old->recipient, "alice");
  EXPECT_FALSE(old->copy_nonce.has_value());
  Result<std::vector<Asset>> copies = assets.ListCopies(hash);
  ASSERT_TRUE(copies.ok()) << copies.status().ToString();
  ASSERT_EQ(copies->size(), 1u);
  EXPECT_EQ((*copies)[0].id, "ast_00000000000000aa");
}

TEST(SchemaTest, FailingMigrationLeavesPreviousVersion) {
  TempDir dir;
  Database db = *Database::Open(dir.Sub("m.db"));
  const Migration good[] = {{1, "CREATE TABLE a (x INTEGER)"}};
  const Migration bad[] = {{1, "CREATE TABLE a (x INTEGER)"},
                           {2, "CREATE TABLE b (y INTEGER); INSERT INTO nope VALUES (1)"}};
  PM_ASSERT_OK(ApplyMigrations(db, good));
  Status s = ApplyMigrations(db, bad);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("migration 2"), std::string::npos) << s.message();
  EXPECT_EQ(*db.QueryInt64("PRAGMA user_version"), 1);
  // Table b of the failed migration was rolled back with it.
  EXPECT_EQ(*db.QueryInt64("SELECT COUNT(*) FROM sqlite_master WHERE name = 'b'"), 0);
}

TEST(SchemaTest, RefusesNewerDatabaseAndMisnumberedList) {
  TempDir dir;
  Database db = *Database::Open(dir.Sub("m.db"));
  const Migration two[] = {{1, "CREATE TABLE a (x INTEGER)"}, {2, "CREATE TABLE b (x INTEGER)"}};
  const Migration one[] = {{1, "CREATE TABLE a (x INTEGER)"}};
  const Migration gap[] = {{1, "SELECT 1"}, {3, "SELECT 1"}};
  PM_ASSERT_OK(ApplyMigrations(db, two));
  EXPECT_EQ(ApplyMigrations(db, one).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(ApplyMigrations(db, gap).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::storage
