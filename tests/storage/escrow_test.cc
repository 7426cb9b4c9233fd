#include "storage/escrow.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <future>
#include <stdexcept>
#include <thread>

#include "storage/testing/fault_injecting_file_system.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::CountRows;
using testing::FakeClock;
using testing::FaultInjectingFileSystem;
using testing::TempDir;

TEST(EscrowTest, OpenCreatesLayoutAndReopens) {
  TempDir dir;
  FakeClock clock;
  const std::string data = dir.Sub("data/nested");
  {
    auto e = testing::OpenEscrow(data, clock);
    ASSERT_NE(e, nullptr);
    PM_ASSERT_OK(e->WithTransaction([](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
      return tx.audit().Append({"init", "CreateKey", "k", "OK"}).status();
    }));
  }
  EXPECT_TRUE(std::filesystem::is_directory(data + "/blobs"));
  struct stat st;
  ASSERT_EQ(::stat((data + "/escrow.db").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  ASSERT_EQ(::stat(data.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0700u);

  auto e = testing::OpenEscrow(data, clock);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(CountRows(*e, "key_versions"), 1);
  EXPECT_TRUE(e->VerifyAuditLog()->ok);
  PM_ASSERT_OK(e->WithReadTransaction([](Tx& tx) -> Status {
    EXPECT_EQ(*tx.db().QueryText("PRAGMA journal_mode"), "wal");
    EXPECT_EQ(*tx.db().QueryInt64("PRAGMA foreign_keys"), 1);
    EXPECT_EQ(*tx.db().QueryInt64("PRAGMA synchronous"), 2);
    EXPECT_GT(*tx.db().QueryInt64("PRAGMA busy_timeout"), 0);
    return Status::Ok();
  }));
}

// Issue 14, finding 7: nothing stopped two servers from opening one data dir.
TEST(EscrowTest, RegressionASecondOpenOfTheDataDirIsRefused) {
  TempDir dir;
  FakeClock clock;
  auto first = testing::OpenEscrow(dir.path(), clock);
  EscrowOptions options;
  options.data_dir = dir.path();
  Result<std::unique_ptr<Escrow>> second = Escrow::Open(options, testing::TestMasterKey());
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(second.status().message().find(dir.path() + "/LOCK is locked"), std::string::npos)
      << second.status().ToString();
  first.reset();  // releases the lock
  EXPECT_NE(testing::OpenEscrow(dir.path(), clock), nullptr);
}

// Issue 14, finding 7: every call's authentication took the escrow's global
// mutex, so it waited behind any write transaction (and its fsync) and behind
// VerifyAuditLog's walk of the whole chain.
TEST(EscrowTest, RegressionAuthenticationDoesNotWaitForAWriteTransaction) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  NewToken token;
  PM_ASSERT_OK(e->WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create("t", Role::kLegal));
    return tx.audit().Append({"c", "CreateToken", token.info.id, "OK"}).status();
  }));
  std::promise<void> inside, release;
  std::shared_future<void> released = release.get_future().share();
  std::thread writer([&] {
    (void)e->WithTransaction([&](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("held").status());
      PM_RETURN_IF_ERROR(tx.audit().Append({"c", "CreateKey", "held", "OK"}).status());
      inside.set_value();
      released.wait();  // the write transaction stays open
      return Status::Ok();
    });
  });
  inside.get_future().wait();
  auto auth = std::async(std::launch::async, [&] { return e->Authenticate(token.token); });
  auto head = std::async(std::launch::async, [&] { return e->AuditHeadNow(); });
  auto verify = std::async(std::launch::async, [&] { return e->VerifyAuditLog(); });
  // A liveness check, not a timing one: before the fix these never finished
  // while the writer held the mutex.
  const bool done = auth.wait_for(std::chrono::seconds(20)) == std::future_status::ready &&
                    head.wait_for(std::chrono::seconds(20)) == std::future_status::ready &&
                    verify.wait_for(std::chrono::seconds(20)) == std::future_status::ready;
  release.set_value();
  writer.join();
  ASSERT_TRUE(done) << "a read waited for the open write transaction";
  Result<Principal> p = auth.get();
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_EQ(p->role, Role::kLegal);
  // The reads saw the committed state before the open transaction.
  EXPECT_EQ(head.get()->seq, 2);
  Result<AuditVerification> v = verify.get();
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->ok) << v->reason;
  EXPECT_EQ(v->entries_checked, 2);
  EXPECT_EQ(e->AuditHeadNow()->seq, 3);  // and the writer committed afterwards
}

TEST(EscrowTest, FailedCallbackRollsBack) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  Status s = e->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
    PM_RETURN_IF_ERROR(tx.audit().Append({"c", "CreateKey", "k", "OK"}).status());
    return InvalidArgument("changed my mind");
  });
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);
  EXPECT_EQ(CountRows(*e, "audit_log"), 1);  // the genesis entry only
  EXPECT_TRUE(e->VerifyAuditLog()->ok);      // the head rolled back too
}

TEST(EscrowTest, ThrowingCallbackRollsBackAndReturnsInternal) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  Status s = e->WithTransaction([](Tx& tx) -> Status {
    (void)tx.keys().Create("k");
    throw std::runtime_error("boom");
  });
  EXPECT_EQ(s.code(), StatusCode::kInternal);
  EXPECT_NE(s.message().find("boom"), std::string::npos);
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);
}

// Fail closed, three ways: the audit insert fails (an injected trigger), the
// callback ignores a failed Append, or it forgets to append at all.
TEST(EscrowTest, ChangesWithoutADurableAuditEntryRollBack) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  {
    Database db = *Database::Open(e->database_path());
    PM_ASSERT_OK(
        db.Exec("CREATE TRIGGER fail_audit BEFORE INSERT ON audit_log "
                "BEGIN SELECT RAISE(ABORT, 'injected audit failure'); END"));
  }
  Status s = e->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
    return tx.audit().Append({"c", "CreateKey", "k", "OK"}).status();
  });
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("injected audit failure"), std::string::npos) << s.ToString();
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);

  s = e->WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
    (void)tx.audit().Append({"c", "CreateKey", "k", "OK"});  // error ignored
    return Status::Ok();
  });
  EXPECT_EQ(s.code(), StatusCode::kInternal) << s.ToString();
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);

  {
    Database db = *Database::Open(e->database_path());
    PM_ASSERT_OK(db.Exec("DROP TRIGGER fail_audit"));
  }
  s = e->WithTransaction([](Tx& tx) { return tx.keys().Create("k").status(); });
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);

  // A read-and-reveal transaction with only an audit entry is fine.
  PM_ASSERT_OK(e->WithTransaction([](Tx& tx) {
    return tx.audit().Append({"c", "ListKeys", "", "OK"}).status();
  }));
  EXPECT_EQ(CountRows(*e, "audit_log"), 2);  // genesis and ListKeys
}

TEST(EscrowTest, ReadTransactionsCannotWrite) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  Status s = e->WithReadTransaction([](Tx& tx) -> Status {
    EXPECT_TRUE(tx.read_only());
    return tx.keys().Create("k").status();
  });
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(CountRows(*e, "key_versions"), 0);
  // query_only is lifted again for the next write transaction.
  PM_ASSERT_OK(e->AppendAudit({"c", "r", "o", "OK"}));
}

TEST(EscrowTest, NestedTransactionsAreRefused) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  Status inner;
  PM_ASSERT_OK(e->WithReadTransaction([&](Tx&) {
    inner = e->WithTransaction([](Tx&) { return Status::Ok(); });
    return Status::Ok();
  }));
  EXPECT_EQ(inner.code(), StatusCode::kFailedPrecondition);
}

TEST(EscrowTest, ConcurrentTransactionsFromManyThreads) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  constexpr int kThreads = 6, kPerThread = 25;
  std::vector<std::thread> threads;
  std::atomic<int> failures{0};
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        Status s = e->WithTransaction([&](Tx& tx) -> Status {
          PM_ASSIGN_OR_RETURN(NewToken tok, tx.tokens().Create("t", Role::kPipeline));
          return tx.audit()
              .Append({"thread" + std::to_string(t), "CreateToken", tok.info.id, "OK"})
              .status();
        });
        if (!s.ok()) ++failures;
        if (e->Authenticate("pmk_nothing").status().code() != StatusCode::kUnauthenticated)
          ++failures;
      }
    });
  }
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(CountRows(*e, "tokens"), kThreads * kPerThread);
  Result<AuditVerification> v = e->VerifyAuditLog();
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->ok) << v->reason;
  EXPECT_EQ(v->entries_checked, kThreads * kPerThread + 1);  // and the genesis
}

// The server's Embed order: blobs first, then the row + audit in one
// transaction. A failing blob fsync or rename aborts before any row exists.
TEST(EscrowTest, BlobFailureLeavesNoRowAndNoBlob) {
  using Op = FaultInjectingFileSystem::Op;
  for (Op op : {Op::kSync, Op::kRename, Op::kSyncDir}) {
    SCOPED_TRACE(static_cast<int>(op));
    TempDir dir;
    FakeClock clock;
    FaultInjectingFileSystem fs;
    auto e = testing::OpenEscrow(dir.path(), clock, &fs);
    PM_ASSERT_OK(e->WithTransaction([](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
      return tx.audit().Append({"c", "CreateKey", "k", "OK"}).status();
    }));
    const std::string original = "original cloud bytes", marked = "marked cloud bytes";
    bool inject = true;
    auto embed = [&]() -> Status {
      PM_ASSIGN_OR_RETURN(std::string o, e->blobs().Put(original));
      if (inject) fs.FailOn(op);  // the marked blob's write fails
      PM_ASSIGN_OR_RETURN(std::string m, e->blobs().Put(marked));
      return e->WithTransaction([&](Tx& tx) -> Status {
        NewAsset a;
        a.input_format = "ply";
        a.input_sha256 = o;
        a.original_blob = o;
        a.marked_blob = m;
        a.record_blob = m;
        a.key_name = "k";
        a.key_version = 1;
        PM_ASSIGN_OR_RETURN(CreateAssetResult c, tx.assets().Create(a));
        return tx.audit().Append({"c", "Embed", c.asset.id, "OK"}).status();
      });
    };
    EXPECT_FALSE(embed().ok());
    fs.DisarmAll();
    inject = false;
    EXPECT_EQ(CountRows(*e, "assets"), 0);
    EXPECT_FALSE(*e->blobs().Exists(Sha256Hex(marked)));
    EXPECT_TRUE(*e->blobs().Exists(Sha256Hex(original)));  // an orphan until GC
    PM_ASSERT_OK(embed());
    EXPECT_EQ(CountRows(*e, "assets"), 1);
  }
}

TEST(EscrowTest, GarbageCollectionKeepsReferencedAndYoungBlobs) {
  TempDir dir;
  FakeClock clock;
  auto e = testing::OpenEscrow(dir.path(), clock);
  clock.Set(testing::SystemNowMicrosForTest());
  const std::string used = *e->blobs().Put("used");
  const std::string cached = *e->blobs().Put("cached patch");
  const std::string orphan = *e->blobs().Put("orphan");
  PM_ASSERT_OK(e->WithTransaction([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
    NewAsset a;
    a.input_format = "ply";
    a.input_sha256 = a.original_blob = a.marked_blob = a.record_blob = used;
    a.key_name = "k";
    a.key_version = 1;
    PM_ASSIGN_OR_RETURN(CreateAssetResult c, tx.assets().Create(a));
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(c.asset.id, 0, cached));
    return tx.audit().Append({"c", "Embed", c.asset.id, "OK"}).status();
  }));
  Result<GcReport> young = e->CollectGarbage();  // now: everything is within the grace period
  ASSERT_TRUE(young.ok()) << young.status().ToString();
  EXPECT_TRUE(young->removed.empty());
  EXPECT_EQ(young->kept_young, 1u);

  clock.Advance(int64_t{2} * 24 * 3600 * 1000000);  // two days later
  Result<GcReport> old = e->CollectGarbage();
  ASSERT_TRUE(old.ok());
  EXPECT_EQ(old->removed, std::vector<std::string>{orphan});
  EXPECT_EQ(old->kept_referenced, 2u);
  EXPECT_TRUE(*e->blobs().Exists(used));
  EXPECT_TRUE(*e->blobs().Exists(cached));
  EXPECT_FALSE(*e->blobs().Exists(orphan));
}

}  // namespace
}  // namespace pointmark::storage
