// Faults in SQLite's own I/O (issue 14): the fault-injecting VFS on real
// database files, Database and Escrow on top of it. Every write, fsync and
// ENOSPC of an operation is failed in turn; the operation must fail with a
// clear error, lose nothing committed before, and the connection or escrow
// must work again once the fault is gone. The same sweep over a whole Embed
// is tests/server/embed_faults_test.cc.
#include "storage/testing/fault_injecting_vfs.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>

#include "storage/database.h"
#include "storage/escrow.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::FaultInjectingVfs;
using testing::TempDir;
using Op = FaultInjectingVfs::Op;
using Fault = FaultInjectingVfs::Fault;
using Kind = FaultInjectingVfs::FileKind;

// One VFS for the whole binary: registration is process-global.
FaultInjectingVfs& Vfs() {
  static FaultInjectingVfs* vfs = [] {
    Result<std::unique_ptr<FaultInjectingVfs>> v = FaultInjectingVfs::Register("pm-sqlite-faults");
    if (!v.ok()) {
      std::fprintf(stderr, "cannot register the test VFS: %s\n", v.status().ToString().c_str());
      std::abort();
    }
    return std::move(v).value().release();
  }();
  return *vfs;
}

// Resets the counters and disarms on entry and exit, so one test's leftovers
// never reach the next.
class SqliteFaultsTest : public ::testing::Test {
 protected:
  SqliteFaultsTest() : vfs_(Vfs()) { Clear(); }
  ~SqliteFaultsTest() override { Clear(); }
  void Clear() {
    vfs_.Disarm();
    vfs_.ResetCounts();
    vfs_.SetSyncsReachDisk(true);
  }

  Database OpenDb(const std::string& path) {
    DatabaseOptions options;
    options.vfs = vfs_.name();
    Result<Database> db = Database::Open(path, options);
    EXPECT_TRUE(db.ok()) << db.status().ToString();
    return std::move(db).value();
  }
  // One write transaction: a row and its index entry.
  static Status InsertRow(Database& db, int64_t i) {
    PM_ASSIGN_OR_RETURN(Transaction tx, Transaction::Begin(db, Transaction::Mode::kImmediate));
    PM_ASSIGN_OR_RETURN(Statement st, db.Prepare("INSERT INTO t (i, s) VALUES (?1, ?2)"));
    st.Bind(1, i).Bind(2, std::string(300, static_cast<char>('a' + i % 26)));
    PM_RETURN_IF_ERROR(st.Run());
    return tx.Commit();
  }
  static int64_t Rows(Database& db) { return *db.QueryInt64("SELECT COUNT(*) FROM t"); }

  FaultInjectingVfs& vfs_;
};

TEST_F(SqliteFaultsTest, UnknownVfsNameFailsTheOpen) {
  TempDir dir;
  DatabaseOptions options;
  options.vfs = "no-such-vfs";
  Result<Database> db = Database::Open(dir.Sub("a.db"), options);
  ASSERT_FALSE(db.ok());
  EXPECT_NE(db.status().message().find("no such vfs"), std::string::npos) << db.status().ToString();
}

TEST_F(SqliteFaultsTest, CountsTheWritesAndFsyncsOfARealDatabaseFile) {
  TempDir dir;
  {
    Database db = OpenDb(dir.Sub("a.db"));
    PM_ASSERT_OK(
        db.Exec("CREATE TABLE t (i INTEGER PRIMARY KEY, s TEXT); CREATE INDEX ts ON t(s)"));
    vfs_.ResetCounts();
    PM_ASSERT_OK(InsertRow(db, 1));
    // WAL mode: a commit appends frames to the WAL and fsyncs it (FULL);
    // the database file itself is written only by checkpoints.
    EXPECT_GT(vfs_.calls(Op::kWrite, Kind::kWal), 0);
    EXPECT_GT(vfs_.calls(Op::kSync, Kind::kWal), 0);
    EXPECT_EQ(vfs_.calls(Op::kWrite, Kind::kMainDb), 0);
    EXPECT_EQ(vfs_.calls(Op::kWrite), vfs_.calls(Op::kWrite, Kind::kWal));
    EXPECT_EQ(vfs_.injected(), 0);
  }
  // What it wrote is an ordinary database, readable without the wrapper.
  Database plain = *Database::Open(dir.Sub("a.db"));
  EXPECT_EQ(*plain.QueryText("PRAGMA integrity_check"), "ok");
  EXPECT_EQ(Rows(plain), 1);
}

// Every write, then every fsync, of one commit failed in turn on one
// connection: each commit fails with SQLite's words for it and leaves no row;
// the earlier rows stay; the very next commit on that connection succeeds.
TEST_F(SqliteFaultsTest, EachFailedWriteOrFsyncRollsBackAndTheConnectionRecovers) {
  TempDir dir;
  Database db = OpenDb(dir.Sub("a.db"));
  PM_ASSERT_OK(db.Exec("CREATE TABLE t (i INTEGER PRIMARY KEY, s TEXT); CREATE INDEX ts ON t(s)"));
  PM_ASSERT_OK(InsertRow(db, 0));
  vfs_.ResetCounts();
  PM_ASSERT_OK(InsertRow(db, 1));
  const int64_t writes = vfs_.calls(Op::kWrite), syncs = vfs_.calls(Op::kSync);
  ASSERT_GT(writes, 0);
  ASSERT_GT(syncs, 0);

  int64_t next = 2, committed = 2;
  struct Sweep {
    Op op;
    Fault fault;
    int64_t steps;
    StatusCode code;
    const char* words;
  };
  for (const Sweep& sweep :
       {Sweep{Op::kWrite, Fault::kIoError, writes, StatusCode::kInternal, "disk I/O error"},
        Sweep{Op::kWrite, Fault::kDiskFull, writes, StatusCode::kResourceExhausted,
              "database or disk is full"},
        Sweep{Op::kSync, Fault::kIoError, syncs, StatusCode::kInternal, "disk I/O error"}}) {
    for (int64_t k = 1; k <= sweep.steps; ++k) {
      SCOPED_TRACE("op " + std::to_string(static_cast<int>(sweep.op)) + " fault " +
                   std::to_string(static_cast<int>(sweep.fault)) + " step " + std::to_string(k));
      const int64_t injected_before = vfs_.injected();
      vfs_.FailOn(sweep.op, k, sweep.fault);
      Status failed = InsertRow(db, next++);
      vfs_.Disarm();
      ASSERT_EQ(vfs_.injected(), injected_before + 1);
      ASSERT_FALSE(failed.ok());
      EXPECT_EQ(failed.code(), sweep.code) << failed.ToString();
      EXPECT_NE(failed.message().find(sweep.words), std::string::npos) << failed.ToString();
      EXPECT_FALSE(db.in_transaction());
      EXPECT_EQ(Rows(db), committed);
      PM_ASSERT_OK(InsertRow(db, next++));
      ++committed;
    }
  }
  EXPECT_EQ(*db.QueryText("PRAGMA integrity_check"), "ok");
}

// A disk that stays full: every commit fails with kResourceExhausted, reads
// go on, and writes work again as soon as there is space.
TEST_F(SqliteFaultsTest, StickyDiskFullRefusesWritesUntilSpaceIsFreed) {
  TempDir dir;
  Database db = OpenDb(dir.Sub("a.db"));
  PM_ASSERT_OK(db.Exec("CREATE TABLE t (i INTEGER PRIMARY KEY, s TEXT); CREATE INDEX ts ON t(s)"));
  PM_ASSERT_OK(InsertRow(db, 0));
  vfs_.FailOn(Op::kWrite, 1, Fault::kDiskFull, /*sticky=*/true);
  for (int i = 1; i <= 3; ++i) {
    Status s = InsertRow(db, i);
    EXPECT_EQ(s.code(), StatusCode::kResourceExhausted) << s.ToString();
    EXPECT_EQ(Rows(db), 1);
  }
  EXPECT_GE(vfs_.injected(), 3);
  vfs_.Disarm();
  PM_ASSERT_OK(InsertRow(db, 4));
  EXPECT_EQ(Rows(db), 2);
}

// Issue 14, fault injection: PRAGMA journal_mode = WAL on a new file writes
// the header in a transaction that commits when the statement finishes.
// Database::Open read the pragma's "wal" and finalized it unfinished, so a
// failed write or fsync of that commit was dropped: Open succeeded and the
// connection went on in rollback-journal mode. Now each fault fails the Open,
// and an Open that succeeds is in WAL mode (its writes go to the WAL only).
TEST_F(SqliteFaultsTest, RegressionAFailedSwitchToWalFailsTheOpen) {
  DatabaseOptions options;
  options.vfs = vfs_.name();
  int64_t steps[2] = {};
  {
    TempDir dir;
    vfs_.ResetCounts();
    ASSERT_TRUE(Database::Open(dir.Sub("a.db"), options).ok());
    steps[0] = vfs_.calls(Op::kWrite);
    steps[1] = vfs_.calls(Op::kSync);
  }
  ASSERT_GT(steps[0], 0);
  ASSERT_GT(steps[1], 0);
  int64_t failed = 0;
  for (Op op : {Op::kWrite, Op::kSync}) {
    for (int64_t k = 1; k <= steps[static_cast<int>(op)]; ++k) {
      SCOPED_TRACE("op " + std::to_string(static_cast<int>(op)) + " step " + std::to_string(k));
      TempDir dir;
      vfs_.FailOn(op, k);
      Result<Database> db = Database::Open(dir.Sub("a.db"), options);
      vfs_.Disarm();
      if (!db.ok()) {
        ++failed;
        EXPECT_EQ(db.status().code(), StatusCode::kInternal) << db.status().ToString();
        EXPECT_NE(db.status().message().find("disk I/O error"), std::string::npos)
            << db.status().ToString();
        continue;
      }
      EXPECT_EQ(*db->QueryText("PRAGMA journal_mode"), "wal");
      vfs_.ResetCounts();
      PM_ASSERT_OK(db->Exec("CREATE TABLE t (i INTEGER)"));
      EXPECT_EQ(vfs_.calls(Op::kWrite, Kind::kMainDb), 0);
      EXPECT_EQ(vfs_.calls(Op::kWrite, Kind::kJournal), 0);
    }
  }
  EXPECT_EQ(failed, steps[0] + steps[1]);
}

// Issue 14, fault injection: a commit whose WAL fsync failed was reported as
// a plain failure ("commit: ... disk I/O error"), yet its commit frame was in
// the WAL: a copy of the files taken then (what a crash leaves) recovered the
// row. Now such a commit says its outcome is unknown, and no other failed
// write or fsync of a commit ever reappears.
TEST_F(SqliteFaultsTest, RegressionACommitWhoseFsyncFailedSaysItsOutcomeIsUnknown) {
  auto fresh = [&](const TempDir& dir) {
    Database db = OpenDb(dir.Sub("a.db"));
    EXPECT_TRUE(
        db.Exec("CREATE TABLE t (i INTEGER PRIMARY KEY, s TEXT); CREATE INDEX ts ON t(s)").ok());
    EXPECT_TRUE(InsertRow(db, 0).ok());  // the WAL exists from here on
    return db;
  };
  int64_t steps[2] = {};
  {
    TempDir dir;
    Database db = fresh(dir);
    vfs_.ResetCounts();
    PM_ASSERT_OK(InsertRow(db, 1));
    steps[0] = vfs_.calls(Op::kWrite);
    steps[1] = vfs_.calls(Op::kSync);
  }
  int reappeared = 0;
  for (Op op : {Op::kWrite, Op::kSync}) {
    for (int64_t k = 1; k <= steps[static_cast<int>(op)]; ++k) {
      SCOPED_TRACE("op " + std::to_string(static_cast<int>(op)) + " step " + std::to_string(k));
      TempDir dir;
      Database db = fresh(dir);
      vfs_.FailOn(op, k);
      const Status failed = InsertRow(db, 1);
      vfs_.Disarm();
      ASSERT_FALSE(failed.ok());
      EXPECT_EQ(Rows(db), 1);  // not visible to the live connection
      std::filesystem::copy_file(dir.Sub("a.db"), dir.Sub("image.db"));
      std::filesystem::copy_file(dir.Sub("a.db-wal"), dir.Sub("image.db-wal"));
      Database image = *Database::Open(dir.Sub("image.db"));
      EXPECT_EQ(*image.QueryText("PRAGMA integrity_check"), "ok");
      if (Rows(image) == 2) {
        ++reappeared;
        EXPECT_EQ(failed.message().rfind(kCommitOutcomeUnknown, 0), 0u) << failed.ToString();
      } else {
        EXPECT_EQ(Rows(image), 1);
      }
    }
  }
  // The case is real: the commit's fsync is the last step, after the frame.
  EXPECT_GT(reappeared, 0);
}

// An escrow with one key and `audits` audit entries beyond it.
Status Populate(Escrow& e, int audits) {
  PM_RETURN_IF_ERROR(e.WithTransaction([](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("k").status());
    return tx.audit().Append({"c", "CreateKey", "k", "OK"}).status();
  }));
  for (int i = 0; i < audits; ++i) {
    PM_RETURN_IF_ERROR(e.AppendAudit({"c", "Note", std::to_string(i), "OK"}));
  }
  return Status::Ok();
}

std::unique_ptr<Escrow> OpenThrough(const std::string& dir, const FakeClock& clock,
                                    const std::string& vfs, Status* status = nullptr) {
  EscrowOptions options;
  options.data_dir = dir;
  options.clock = clock.AsClock();
  options.sqlite_vfs = vfs;
  Result<std::unique_ptr<Escrow>> e = Escrow::Open(options, testing::TestMasterKey());
  if (status != nullptr) *status = e.status();
  return e.ok() ? std::move(e).value() : nullptr;
}

// Escrow::Open on an empty directory creates the schema and the genesis entry
// in several transactions. A fault in any of their writes or fsyncs fails the
// Open with the cause; the next Open of the same directory, without the
// fault, completes it into a valid escrow.
TEST_F(SqliteFaultsTest, FaultsWhileCreatingAnEscrowLeaveItToBeCompletedByTheNextOpen) {
  vfs_.SetSyncsReachDisk(false);  // ~70 trials: the handling is tested, not the disk
  FakeClock clock;
  int64_t writes = 0, syncs = 0;
  {
    TempDir dir;
    vfs_.ResetCounts();
    std::unique_ptr<Escrow> e = OpenThrough(dir.path(), clock, vfs_.name());
    ASSERT_NE(e, nullptr);
    writes = vfs_.calls(Op::kWrite);  // before the checkpoint at close
    syncs = vfs_.calls(Op::kSync);
  }
  ASSERT_GT(writes, 0);
  ASSERT_GT(syncs, 0);
  int failed = 0;
  for (Op op : {Op::kWrite, Op::kSync}) {
    for (int64_t k = 1; k <= (op == Op::kWrite ? writes : syncs); ++k) {
      SCOPED_TRACE("op " + std::to_string(static_cast<int>(op)) + " step " + std::to_string(k));
      TempDir dir;
      vfs_.ResetCounts();
      vfs_.FailOn(op, k);
      Status open_status;
      std::unique_ptr<Escrow> e = OpenThrough(dir.path(), clock, vfs_.name(), &open_status);
      vfs_.Disarm();
      EXPECT_EQ(vfs_.injected(), 1);
      if (e == nullptr) {
        ++failed;
        EXPECT_EQ(open_status.code(), StatusCode::kInternal) << open_status.ToString();
        EXPECT_NE(open_status.message().find("disk I/O error"), std::string::npos)
            << open_status.ToString();
        e = OpenThrough(dir.path(), clock, "", &open_status);
        ASSERT_NE(e, nullptr) << open_status.ToString();
      }
      PM_ASSERT_OK(Populate(*e, 1));
      Result<AuditVerification> v = e->VerifyAuditLog();
      ASSERT_TRUE(v.ok()) << v.status().ToString();
      EXPECT_TRUE(v->ok) << v->reason;
      EXPECT_EQ(v->entries_checked, 3);  // genesis, CreateKey, Note
    }
  }
  // Every write and fsync of Open is part of a commit, so each fault fails it.
  EXPECT_EQ(failed, writes + syncs);
  std::printf("escrow creation: %lld writes, %lld fsyncs; %d faults, each failed the Open\n",
              static_cast<long long>(writes), static_cast<long long>(syncs), failed);
}

// Closing the escrow checkpoints the WAL into escrow.db. A failed write or
// fsync there cannot be reported (a destructor), so it must at least lose
// nothing: the WAL stays and the next Open recovers every committed entry.
TEST_F(SqliteFaultsTest, FaultsInTheCheckpointAtCloseLoseNothing) {
  vfs_.SetSyncsReachDisk(false);
  FakeClock clock;
  TempDir base;
  {
    std::unique_ptr<Escrow> e = OpenThrough(base.path(), clock, "");
    ASSERT_NE(e, nullptr);
  }
  auto run = [&](const std::string& dir, const std::function<void()>& arm) -> AuditHead {
    std::filesystem::copy(base.path(), dir, std::filesystem::copy_options::recursive);
    std::unique_ptr<Escrow> e = OpenThrough(dir, clock, vfs_.name());
    EXPECT_NE(e, nullptr);
    if (e == nullptr) return {};
    EXPECT_TRUE(Populate(*e, 20).ok());
    Result<AuditHead> head = e->AuditHeadNow();
    EXPECT_TRUE(head.ok());
    vfs_.ResetCounts();
    arm();
    e.reset();  // the checkpoint
    vfs_.Disarm();
    return head.ok() ? *head : AuditHead{};
  };
  TempDir counting;
  run(counting.Sub("d"), [] {});
  const int64_t steps[3] = {vfs_.calls(Op::kWrite), vfs_.calls(Op::kSync),
                            vfs_.calls(Op::kTruncate)};
  ASSERT_GT(steps[0], 0);  // the checkpoint copies pages into escrow.db
  ASSERT_GT(steps[1], 0);
  int64_t faults = 0;
  for (Op op : {Op::kWrite, Op::kSync, Op::kTruncate}) {
    for (int64_t k = 1; k <= steps[static_cast<int>(op)]; ++k) {
      SCOPED_TRACE("op " + std::to_string(static_cast<int>(op)) + " step " + std::to_string(k));
      TempDir dir;
      const AuditHead head = run(dir.Sub("d"), [&] { vfs_.FailOn(op, k); });
      faults += vfs_.injected();  // run() reset the counts before arming
      std::unique_ptr<Escrow> e = OpenThrough(dir.Sub("d"), clock, "");
      ASSERT_NE(e, nullptr);
      PM_ASSERT_OK(e->WithReadTransaction([](Tx& tx) -> Status {
        PM_ASSIGN_OR_RETURN(std::string check, tx.db().QueryText("PRAGMA integrity_check"));
        EXPECT_EQ(check, "ok");
        return Status::Ok();
      }));
      Result<AuditVerification> v = e->VerifyAuditLog(head);  // nothing rolled back
      ASSERT_TRUE(v.ok()) << v.status().ToString();
      EXPECT_TRUE(v->ok) << v->reason;
      EXPECT_EQ(v->head.seq, head.seq);
    }
  }
  EXPECT_EQ(faults, steps[0] + steps[1] + steps[2]);
  std::printf("checkpoint at close: %lld writes, %lld fsyncs, %lld truncates; %lld faults\n",
              static_cast<long long>(steps[0]), static_cast<long long>(steps[1]),
              static_cast<long long>(steps[2]), static_cast<long long>(faults));
}

}  // namespace
}  // namespace pointmark::storage
