// The PostgreSQL backend against a real server the test starts
// (storage/testing/postgres_server.h): the SQL layer's types and errors, the
// escrow on it, and several escrows on one database as server replicas are.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <thread>
#include <vector>

#include "storage/database.h"
#include "storage/escrow.h"
#include "storage/escrow_copy.h"
#include "storage/schema.h"
#include "storage/testing/postgres_server.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::CountRows;
using testing::FakeClock;
using testing::PostgresServer;
using testing::TempDir;

class PostgresTest : public ::testing::Test {
 protected:
  void SetUp() override {
    Result<PostgresServer*> pg = PostgresServer::Shared();
    ASSERT_TRUE(pg.ok()) << pg.status().ToString();
    pg_ = *pg;
    Result<std::string> url = pg_->CreateDatabase(pg_->UniqueName("pmtest"));
    ASSERT_TRUE(url.ok()) << url.status().ToString();
    url_ = *url;
  }

  std::unique_ptr<Escrow> Open(const std::string& data_dir, const FakeClock& clock,
                               const MasterKey& key = testing::TestMasterKey()) {
    EscrowOptions options;
    options.data_dir = data_dir;
    options.database = url_;
    options.clock = clock.AsClock();
    Result<std::unique_ptr<Escrow>> e = Escrow::Open(options, key);
    EXPECT_TRUE(e.ok()) << e.status().ToString();
    return e.ok() ? std::move(e).value() : nullptr;
  }

  PostgresServer* pg_ = nullptr;
  std::string url_;
};

NewAsset TestAsset(const std::string& external_id, int i) {
  NewAsset a;
  a.external_id = external_id;
  a.name = "asset " + std::to_string(i);
  a.recipient = "studio";
  a.input_format = "ply";
  a.input_sha256 = testing::FakeHash(1);
  a.original_blob = testing::FakeHash(2);
  a.marked_blob = testing::FakeHash(3 + i);
  a.record_blob = testing::FakeHash(1000 + i);
  a.key_name = "default";
  a.key_version = 1;
  a.point_count = 34835;
  return a;
}

TEST_F(PostgresTest, EveryColumnTypeRoundTrips) {
  Result<Database> db = Database::OpenPostgres(url_);
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  EXPECT_EQ(db->backend(), Backend::kPostgres);
  EXPECT_EQ(db->path().find("password"), std::string::npos);
  PM_ASSERT_OK(db->Exec("CREATE TABLE t (i BIGINT, d DOUBLE PRECISION, s TEXT, b BYTEA)"));
  std::string bytes;
  for (int c = 0; c < 256; ++c) bytes.push_back(static_cast<char>(c));
  const double tiny = 1.2345678901234567e-300;
  {
    Result<Statement> st = db->Prepare("INSERT INTO t (i, d, s, b) VALUES (?1, ?2, ?3, ?4)");
    ASSERT_TRUE(st.ok()) << st.status().ToString();
    st->Bind(1, std::numeric_limits<int64_t>::min()).Bind(2, tiny).Bind(3, "caf\xc3\xa9 'x' ?2");
    st->BindBlob(4, bytes);
    PM_ASSERT_OK(st->Run());
    st->Reset();  // unbound parameters are NULL
    PM_ASSERT_OK(st->Run());
  }
  EXPECT_EQ(db->total_changes(), 2);
  // ?4 and ?1 only: parameters a statement does not name may still be bound.
  Result<Statement> q = db->Prepare(
      "SELECT i, d, s, b, b IS NULL FROM t WHERE (?4 = 1 AND i IS NOT NULL) OR ?1 = 'all' "
      "ORDER BY i NULLS LAST");
  ASSERT_TRUE(q.ok()) << q.status().ToString();
  q->Bind(1, "none").Bind(2, "unused").Bind(4, 1);
  Result<bool> row = q->Step();
  ASSERT_TRUE(row.ok()) << row.status().ToString();
  ASSERT_TRUE(*row);
  EXPECT_EQ(q->ColumnInt64(0), std::numeric_limits<int64_t>::min());
  EXPECT_EQ(q->ColumnDouble(1), tiny);
  EXPECT_EQ(q->ColumnText(2), "caf\xc3\xa9 'x' ?2");
  EXPECT_EQ(q->ColumnBlob(3), bytes);
  EXPECT_EQ(q->ColumnInt64(4), 0);  // boolean false
  EXPECT_FALSE(*q->Step());
  q->Reset();
  q->Bind(1, "all").Bind(4, 0);
  ASSERT_TRUE(*q->Step());
  ASSERT_TRUE(*q->Step());
  EXPECT_TRUE(q->IsNull(0));
  EXPECT_EQ(q->ColumnOptionalText(2), std::nullopt);
  EXPECT_EQ(q->ColumnInt64(4), 1);  // boolean true
  // Binding beyond the statement's parameters is an error, as in SQLite.
  q->Reset();
  q->Bind(7, 1);
  EXPECT_EQ(q->Step().status().code(), StatusCode::kInvalidArgument);
}

TEST_F(PostgresTest, ConstraintErrorsMapAsSqliteDoes) {
  Database db = *Database::OpenPostgres(url_);
  PM_ASSERT_OK(
      db.Exec("CREATE TABLE p (id TEXT PRIMARY KEY); "
              "CREATE TABLE c (p TEXT NOT NULL REFERENCES p (id), n BIGINT CHECK (n > 0))"));
  PM_ASSERT_OK(db.Exec("INSERT INTO p VALUES ('a')"));
  EXPECT_EQ(db.Exec("INSERT INTO p VALUES ('a')").code(), StatusCode::kAlreadyExists);
  EXPECT_EQ(db.Exec("INSERT INTO c VALUES ('zz', 1)").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(db.Exec("INSERT INTO c VALUES ('a', 0)").code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(db.Exec("SELEKT 1").code(), StatusCode::kInternal);
  // A failed statement ends the transaction's usefulness; Commit says so.
  Result<Transaction> tx = Transaction::Begin(db, Transaction::Mode::kImmediate);
  ASSERT_TRUE(tx.ok()) << tx.status().ToString();
  EXPECT_FALSE(db.Exec("INSERT INTO p VALUES ('a')").ok());
  EXPECT_FALSE(tx->Commit().ok());
  EXPECT_FALSE(db.in_transaction());
}

TEST_F(PostgresTest, BadUrlIsUnavailableAndNamesNoPassword) {
  Result<Database> db = Database::OpenPostgres("postgresql://pointmark:s3cret@127.0.0.1:1/none");
  ASSERT_FALSE(db.ok());
  EXPECT_EQ(db.status().code(), StatusCode::kUnavailable);
  EXPECT_EQ(db.status().message().find("s3cret"), std::string::npos) << db.status().ToString();
}

TEST_F(PostgresTest, EscrowMigratesChecksTheMasterKeyAndReopens) {
  TempDir dir;
  FakeClock clock;
  {
    auto e = Open(dir.path(), clock);
    ASSERT_NE(e, nullptr);
    EXPECT_EQ(e->backend(), Backend::kPostgres);
    PM_ASSERT_OK(e->WithTransaction([](Tx& tx) -> Status {
      EXPECT_EQ(*tx.db().SchemaVersion(), EscrowSchemaVersion());
      PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
      return tx.audit().Append({"admin", "CreateKey", "default", "OK"}).status();
    }));
    // The data dir holds blobs only: no SQLite file, no exclusive lock.
    EXPECT_FALSE(std::filesystem::exists(dir.Sub("escrow.db")));
  }
  EscrowOptions wrong;
  wrong.data_dir = dir.path();
  wrong.database = url_;
  Result<std::unique_ptr<Escrow>> bad = Escrow::Open(wrong, testing::TestMasterKey('x'));
  EXPECT_EQ(bad.status().code(), StatusCode::kFailedPrecondition) << bad.status().ToString();
  auto again = Open(dir.path(), clock);
  ASSERT_NE(again, nullptr);
  EXPECT_EQ(CountRows(*again, "key_versions"), 1);
  Result<AuditVerification> v = again->VerifyAuditLog();
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->ok) << v->reason;
  EXPECT_EQ(v->entries_checked, 2);
}

TEST_F(PostgresTest, EscrowRollsBackChangesWithoutAuditAndRefusesWritesWhenReading) {
  TempDir dir;
  FakeClock clock;
  auto e = Open(dir.path(), clock);
  ASSERT_NE(e, nullptr);
  Status s = e->WithTransaction([](Tx& tx) { return tx.keys().Create("k").status(); });
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
  s = e->WithReadTransaction([](Tx& tx) { return tx.keys().Create("k").status(); });
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);
  PM_ASSERT_OK(e->AppendAudit({"c", "r", "o", "OK"}));  // read-only was lifted
}

// Replicas starting at once on a new database: each migrates under the write
// lock, and one that waited must see the others' migrations. It did not:
// the version check used to_regclass, which answered from the backend's
// catalog cache ("no schema_version table") after another server had created
// it, so the second server ran migration 1 again ("relation meta already
// exists"). Found by tests/deploy/entrypoint_replicas_test.sh.
TEST_F(PostgresTest, RegressionServersOpeningANewDatabaseAtOnceMigrateItOnce) {
  constexpr int kServers = 4;
  for (int round = 0; round < 3; ++round) {  // a race: three new databases
    Result<std::string> url = pg_->CreateDatabase(pg_->UniqueName("race"));
    ASSERT_TRUE(url.ok()) << url.status().ToString();
    TempDir dir;
    FakeClock clock;
    std::vector<Status> opened(kServers);
    std::vector<std::unique_ptr<Escrow>> escrows(kServers);
    std::vector<std::thread> threads;
    for (int i = 0; i < kServers; ++i) {
      threads.emplace_back([&, i] {
        EscrowOptions options;
        options.data_dir = dir.path();
        options.database = *url;
        options.clock = clock.AsClock();
        Result<std::unique_ptr<Escrow>> e = Escrow::Open(options, testing::TestMasterKey());
        opened[i] = e.status();
        if (e.ok()) escrows[i] = std::move(e).value();
      });
    }
    for (auto& t : threads) t.join();
    for (int i = 0; i < kServers; ++i) {
      EXPECT_TRUE(opened[i].ok()) << "round " << round << " server " << i << ": "
                                  << opened[i].ToString();
    }
    ASSERT_NE(escrows[0], nullptr);
    EXPECT_EQ(CountRows(*escrows[0], "audit_log"), 1);  // one genesis
    EXPECT_EQ(CountRows(*escrows[0], "schema_version"), 1);
    PM_ASSERT_OK(escrows[0]->WithReadTransaction([](Tx& tx) -> Status {
      EXPECT_EQ(*tx.db().SchemaVersion(), EscrowSchemaVersion());
      return Status::Ok();
    }));
  }
}

// Replicas: what one escrow writes, another on the same database sees at its
// next call; tokens, keys and assets alike.
TEST_F(PostgresTest, TwoEscrowsOnOneDatabaseSeeEachOthersWrites) {
  TempDir dir;
  FakeClock clock;
  auto a = Open(dir.path(), clock);
  auto b = Open(dir.path(), clock);  // the same blob dir: no data-dir lock with PostgreSQL
  ASSERT_NE(a, nullptr);
  ASSERT_NE(b, nullptr);
  NewToken token;
  PM_ASSERT_OK(a->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create("pipeline", Role::kPipeline));
    PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
    return tx.audit().Append({"admin", "Setup", "", "OK"}).status();
  }));
  Result<Principal> who = b->Authenticate(token.token);
  ASSERT_TRUE(who.ok()) << who.status().ToString();
  EXPECT_EQ(who->role, Role::kPipeline);

  PM_ASSERT_OK(b->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Rotate("default").status());
    return tx.audit().Append({"admin", "RotateKey", "default", "OK"}).status();
  }));
  PM_ASSERT_OK(a->WithReadTransaction([](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(KeyMaterial m, tx.keys().GetPrimaryKeyMaterial("default"));
    EXPECT_EQ(m.version, 2);
    return Status::Ok();
  }));

  PM_ASSERT_OK(a->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.assets().Create(TestAsset("ext-1", 0)).status());
    return tx.audit().Append({"pipeline", "Embed", "ext-1", "OK"}).status();
  }));
  PM_ASSERT_OK(b->WithReadTransaction([](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::optional<Asset> found, tx.assets().FindByExternalId("ext-1"));
    EXPECT_TRUE(found.has_value());
    return Status::Ok();
  }));

  PM_ASSERT_OK(a->WithTransaction([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.tokens().Revoke(token.info.id).status());
    return tx.audit().Append({"admin", "RevokeToken", token.info.id, "OK"}).status();
  }));
  EXPECT_EQ(b->Authenticate(token.token).status().code(), StatusCode::kUnauthenticated);
}

// The guarantee the issue names: one external id gives one asset even when
// replicas receive it at once, and the audit chain stays one chain.
TEST_F(PostgresTest, ConcurrentEmbedsOfOneExternalIdOnThreeEscrowsGiveOneAsset) {
  TempDir dir;
  FakeClock clock;
  std::vector<std::unique_ptr<Escrow>> replicas;
  for (int r = 0; r < 3; ++r) {
    replicas.push_back(Open(dir.path(), clock));
    ASSERT_NE(replicas.back(), nullptr);
  }
  PM_ASSERT_OK(replicas[0]->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
    return tx.audit().Append({"admin", "CreateKey", "default", "OK"}).status();
  }));
  constexpr int kCalls = 20;
  std::atomic<int> created{0}, repeated{0}, failed{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < kCalls; ++i) {
    threads.emplace_back([&, i] {
      Escrow& e = *replicas[i % replicas.size()];
      Status s = e.WithTransaction([&](Tx& tx) -> Status {
        PM_ASSIGN_OR_RETURN(CreateAssetResult r, tx.assets().Create(TestAsset("same-id", 0)));
        (r.created ? created : repeated)++;
        return tx.audit().Append({"pipeline", "Embed", r.asset.id, "OK"}).status();
      });
      if (!s.ok()) {
        ++failed;
        ADD_FAILURE() << s.ToString();
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failed.load(), 0);
  EXPECT_EQ(created.load(), 1);
  EXPECT_EQ(repeated.load(), kCalls - 1);
  EXPECT_EQ(CountRows(*replicas[2], "assets"), 1);

  // 300 more mixed calls spread over the replicas, then one chain.
  threads.clear();
  for (int t = 0; t < 6; ++t) {
    threads.emplace_back([&, t] {
      Escrow& e = *replicas[t % replicas.size()];
      for (int i = 0; i < 50; ++i) {
        Status s = (i % 3 == 0) ? e.WithTransaction([&](Tx& tx) -> Status {
          PM_ASSIGN_OR_RETURN(NewToken tok, tx.tokens().Create("t", Role::kLegal));
          return tx.audit().Append({"admin", "CreateToken", tok.info.id, "OK"}).status();
        })
                                : e.AppendAudit({"legal", "Verify", std::to_string(i), "OK"});
        if (!s.ok()) ADD_FAILURE() << s.ToString();
      }
    });
  }
  for (auto& t : threads) t.join();
  for (auto& e : replicas) {
    Result<AuditVerification> v = e->VerifyAuditLog();
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_TRUE(v->ok) << v->reason << " at " << v->first_bad_seq;
    EXPECT_EQ(v->entries_checked, 1 + 1 + kCalls + 300);  // genesis, key, embeds, mixed
  }
}

// GC runs on one replica at a time: while another holds the GC lock, it is
// refused, not run twice.
TEST_F(PostgresTest, GarbageCollectionRunsOnOneReplicaAtATime) {
  TempDir dir;
  FakeClock clock;
  auto a = Open(dir.path(), clock);
  ASSERT_NE(a, nullptr);
  Result<GcReport> first = a->CollectGarbage();
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  Database holder = *Database::OpenPostgres(url_);
  EXPECT_EQ(*holder.QueryInt64("SELECT pg_try_advisory_lock(8101827224389542755)::int"), 1);
  Result<GcReport> refused = a->CollectGarbage();
  EXPECT_EQ(refused.status().code(), StatusCode::kUnavailable) << refused.status().ToString();
  PM_ASSERT_OK(holder.Exec("SELECT pg_advisory_unlock_all()"));
  EXPECT_TRUE(a->CollectGarbage().ok());
}

// The cache budget's SQL (an upsert that adds, a grouped join) on PostgreSQL.
TEST_F(PostgresTest, CacheBudgetEvictsTheLeastRecentlyUsedAssetFirst) {
  TempDir dir;
  FakeClock clock;
  auto e = Open(dir.path(), clock);
  ASSERT_NE(e, nullptr);
  std::vector<std::string> ids;
  PM_ASSERT_OK(e->WithTransaction([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
    for (int i = 0; i < 2; ++i) {
      PM_ASSIGN_OR_RETURN(CreateAssetResult a,
                          tx.assets().Create(TestAsset("c" + std::to_string(i), i)));
      ids.push_back(a.asset.id);
      PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(a.asset.id, 0, testing::FakeHash(50 + i), 1000));
      PM_RETURN_IF_ERROR(tx.assets().TouchCache(a.asset.id));
    }
    PM_RETURN_IF_ERROR(tx.assets().TouchCache(ids[0]));  // used twice, last
    return tx.audit().Append({"t", "Setup", "", "OK"}).status();
  }));
  PM_ASSERT_OK(e->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(
        int64_t uses,
        tx.db().QueryInt64("SELECT uses FROM asset_cache_use WHERE asset_id = '" + ids[0] + "'"));
    EXPECT_EQ(uses, 2);
    PM_ASSIGN_OR_RETURN(std::vector<std::string> evicted, tx.assets().EvictCaches(1500));
    EXPECT_EQ(evicted, std::vector<std::string>{ids[1]});
    PM_ASSIGN_OR_RETURN(int64_t total, tx.assets().CacheBytes());
    EXPECT_EQ(total, 1000);
    return tx.audit().Append({"t", "Evict", "", "OK"}).status();
  }));
}

// `pointmark-server migrate`'s copy: every table, and a copy that the same
// master key opens, with the same audit head, tokens, keys and claims.
TEST_F(PostgresTest, SqliteEscrowCopiesIntoPostgresWithTheSameAuditHead) {
  TempDir dir;
  FakeClock clock;
  NewToken token;
  std::string claim_id, asset_id, secret;
  {
    auto sqlite = testing::OpenEscrow(dir.path(), clock);
    ASSERT_NE(sqlite, nullptr);
    PM_ASSERT_OK(sqlite->EnsureEvidenceKey("init").status());
    PM_ASSERT_OK(sqlite->WithTransaction([&](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
      PM_ASSIGN_OR_RETURN(token, tx.tokens().Create("legal team", Role::kLegal));
      PM_ASSIGN_OR_RETURN(CreateAssetResult a, tx.assets().Create(TestAsset("ext", 0)));
      asset_id = a.asset.id;
      PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(asset_id, 0, testing::FakeHash(77)));
      PM_RETURN_IF_ERROR(tx.assets().PutDerived(asset_id, DerivedKind::kRegistrationFeatures,
                                                testing::FakeHash(78)));
      NewClaim c;
      c.asset_id = asset_id;
      c.caller = token.info.id;
      c.suspect_sha256 = testing::FakeHash(79);
      c.decision = Decision::kPresent;
      c.p_value = 3.25e-41;
      c.c_hat = 0.97;
      c.registration_method = "icp";
      PM_ASSIGN_OR_RETURN(Claim claim, tx.claims().Record(c));
      claim_id = claim.id;
      PM_ASSIGN_OR_RETURN(KeyMaterial m, tx.keys().GetPrimaryKeyMaterial("default"));
      secret = m.secret;
      return tx.audit().Append({"admin", "Setup", asset_id, "OK"}).status();
    }));
  }
  Result<EscrowCopyReport> report =
      CopyEscrowToPostgres(dir.path(), url_, testing::TestMasterKey());
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  std::map<std::string, int64_t> rows(report->rows.begin(), report->rows.end());
  EXPECT_EQ(rows["assets"], 1);
  EXPECT_EQ(rows["claims"], 1);
  EXPECT_EQ(rows["tokens"], 1);
  EXPECT_EQ(rows["evidence_keys"], 1);
  EXPECT_EQ(rows["asset_patch_cache"], 1);
  EXPECT_EQ(rows["asset_derived"], 1);
  EXPECT_EQ(rows["audit_log"], report->audit_entries);
  EXPECT_EQ(report->audit_entries, 3);  // genesis, evidence key, setup

  auto copy = Open(dir.path(), clock);
  ASSERT_NE(copy, nullptr);
  EXPECT_TRUE(copy->Authenticate(token.token).ok());
  PM_ASSERT_OK(copy->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(Claim c, tx.claims().Get(claim_id));
    EXPECT_EQ(c.p_value, 3.25e-41);
    PM_ASSIGN_OR_RETURN(KeyMaterial m, tx.keys().GetPrimaryKeyMaterial("default"));
    EXPECT_EQ(m.secret, secret);
    // New rows continue the copied sequences.
    PM_ASSIGN_OR_RETURN(CreateAssetResult second, tx.assets().Create(TestAsset("ext-2", 1)));
    PM_ASSIGN_OR_RETURN(Page<Asset> page, tx.assets().List({}));
    EXPECT_EQ(page.items.size(), 2u);
    return tx.audit().Append({"pipeline", "Embed", second.asset.id, "OK"}).status();
  }));
  Result<AuditVerification> v = copy->VerifyAuditLog(report->audit_head);
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->ok) << v->reason;

  // A second copy into the same database is refused, and changes nothing.
  Result<EscrowCopyReport> again = CopyEscrowToPostgres(dir.path(), url_, testing::TestMasterKey());
  EXPECT_EQ(again.status().code(), StatusCode::kFailedPrecondition) << again.status().ToString();
  EXPECT_EQ(CountRows(*copy, "assets"), 2);
}

// A replica outlives a database restart (or a failover): a connection lost
// between calls is reopened at the next transaction.
TEST(PostgresRestartTest, TheEscrowReconnectsAfterTheDatabaseRestarts) {
  Result<std::unique_ptr<PostgresServer>> pg = PostgresServer::Start();
  ASSERT_TRUE(pg.ok()) << pg.status().ToString();
  Result<std::string> url = (*pg)->CreateDatabase("restart");
  ASSERT_TRUE(url.ok()) << url.status().ToString();
  TempDir dir;
  FakeClock clock;
  EscrowOptions options;
  options.data_dir = dir.path();
  options.database = *url;
  options.clock = clock.AsClock();
  Result<std::unique_ptr<Escrow>> e = Escrow::Open(options, testing::TestMasterKey());
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  PM_ASSERT_OK((*e)->AppendAudit({"c", "before", "", "OK"}));
  PM_ASSERT_OK((*pg)->Restart());
  // The restart closed the escrow's connections; libpq notices at the next
  // use, which is the next transaction's BEGIN: it reconnects there.
  PM_ASSERT_OK((*e)->AppendAudit({"c", "after", "", "OK"}));
  NewToken token;
  PM_ASSERT_OK((*e)->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create("t", Role::kLegal));
    return tx.audit().Append({"admin", "CreateToken", token.info.id, "OK"}).status();
  }));
  EXPECT_TRUE((*e)->Authenticate(token.token).ok());
  Result<AuditVerification> v = (*e)->VerifyAuditLog();
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->ok) << v->reason;
  EXPECT_EQ(v->entries_checked, 4);
}

}  // namespace
}  // namespace pointmark::storage
