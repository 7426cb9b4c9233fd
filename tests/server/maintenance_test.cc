// MaintenanceAdmin (blob garbage collection and its audit) on a real escrow in
// a temp dir, PeriodicTask, and the gc_interval_seconds setting; no gRPC.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <stdexcept>
#include <thread>

#include "server/admin_services.h"
#include "server/config.h"
#include "server/periodic_task.h"
#include "server_test_util.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;

namespace fs = std::filesystem;

constexpr int64_t kDayUs = int64_t{24} * 3600 * 1000000;  // EscrowOptions' default grace

// Sets the file's mtime `age` into the past.
void Age(const std::string& path, std::chrono::hours age = std::chrono::hours(48)) {
  fs::last_write_time(path, fs::file_time_type::clock::now() - age);
}

std::string PutBlob(storage::Escrow* escrow, const std::string& bytes) {
  auto hash = escrow->blobs().Put(bytes);
  EXPECT_TRUE(hash.ok()) << hash.status().ToString();
  return hash.ok() ? *hash : std::string();
}

struct AuditRow {
  std::string caller, rpc, object, result;
};

// The newest `n` audit entries, oldest first.
std::vector<AuditRow> LastAudit(storage::Escrow* escrow, int n) {
  std::vector<AuditRow> rows;
  Status s = escrow->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(int64_t last, tx.db().QueryInt64("SELECT MAX(seq) FROM audit_log"));
    PM_ASSIGN_OR_RETURN(
        storage::Statement st,
        tx.db().Prepare("SELECT caller, rpc, object, result FROM audit_log WHERE seq > ?1 "
                        "ORDER BY seq"));
    st.Bind(1, last - n);
    while (true) {
      PM_ASSIGN_OR_RETURN(bool row, st.Step());
      if (!row) return Status::Ok();
      rows.push_back({st.ColumnText(0), st.ColumnText(1), st.ColumnText(2), st.ColumnText(3)});
    }
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return rows;
}

int64_t AuditEntries(storage::Escrow* escrow) {
  auto v = escrow->VerifyAuditLog();
  EXPECT_TRUE(v.ok() && v->ok);
  return v.ok() ? v->entries_checked : -1;
}

// An asset row whose original, marked, record and two cache blobs are real
// blobs, all of them old enough for GC: only the references protect them.
std::vector<std::string> InsertAgedAsset(storage::Escrow* escrow) {
  std::vector<std::string> hashes;
  for (const char* part : {"original", "marked", "record", "patch 0 basis", "patch 1 basis"}) {
    hashes.push_back(PutBlob(escrow, std::string("asset ") + part));
    Age(escrow->blobs().PathFor(hashes.back()));
  }
  storage::NewAsset row;
  row.name = "aged";
  row.input_format = "ply";
  row.input_sha256 = hashes[0];
  row.original_blob = hashes[0];
  row.marked_blob = hashes[1];
  row.record_blob = hashes[2];
  row.key_name = "default";
  row.key_version = 1;
  Status s = escrow->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(auto made, tx.assets().Create(row));
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(made.asset.id, 0, hashes[3]));
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(made.asset.id, 1, hashes[4]));
    return tx.audit().Append({"test", "Insert", made.asset.id, "OK"}).status();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return hashes;
}

TEST(MaintenanceAdminTest, RemovesOnlyOldUnreferencedBlobsAndAuditsBeforeAndAfter) {
  EscrowFixture f;
  storage::Escrow* escrow = f.escrow();
  const std::vector<std::string> live = InsertAgedAsset(escrow);
  const std::string old_orphan_bytes(3000, 'o');
  const std::string old_orphan = PutBlob(escrow, old_orphan_bytes);
  Age(escrow->blobs().PathFor(old_orphan));
  const std::string young_orphan = PutBlob(escrow, "written a moment ago");
  const std::string stale_temp = escrow->blobs().root() + "/tmp/000000000000000000000000.tmp";
  std::ofstream(stale_temp) << "interrupted write";
  Age(stale_temp);
  const int64_t audits = AuditEntries(escrow);

  MaintenanceAdmin maintenance(escrow, kDayUs);
  auto gc = maintenance.CollectGarbage(f.Call(Role::kAdmin));
  ASSERT_TRUE(gc.ok()) << gc.status().ToString();
  EXPECT_EQ(gc->report.removed, std::vector<std::string>{old_orphan});
  EXPECT_EQ(gc->report.removed_bytes, old_orphan_bytes.size());
  EXPECT_EQ(gc->report.removed_temp_files, 1u);
  EXPECT_EQ(gc->report.kept_referenced, live.size());
  EXPECT_EQ(gc->report.kept_young, 1u);
  EXPECT_EQ(gc->grace_us, kDayUs);

  EXPECT_FALSE(fs::exists(escrow->blobs().PathFor(old_orphan)));
  EXPECT_FALSE(fs::exists(stale_temp));
  EXPECT_TRUE(escrow->blobs().Verify(young_orphan).ok());
  for (const std::string& hash : live) EXPECT_TRUE(escrow->blobs().Verify(hash).ok()) << hash;

  // Two entries, STARTED then the counts, under the caller's token id; the
  // chain stays intact.
  EXPECT_EQ(AuditEntries(escrow), audits + 2);
  std::vector<AuditRow> rows = LastAudit(escrow, 2);
  ASSERT_EQ(rows.size(), 2u);
  const std::string admin_id = f.Call(Role::kAdmin).caller.token_id;
  EXPECT_EQ(rows[0].caller, admin_id);
  EXPECT_EQ(rows[0].rpc, "CollectGarbage");
  EXPECT_EQ(rows[0].result, "STARTED");
  EXPECT_EQ(rows[1].caller, admin_id);
  EXPECT_EQ(rows[1].result, "OK removed 1 blobs " + std::to_string(old_orphan_bytes.size()) +
                                " bytes 1 temp files; kept " + std::to_string(live.size()) +
                                " referenced 1 young");

  // A second run finds nothing more to remove.
  auto again = maintenance.CollectGarbage(f.Call(Role::kAdmin));
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->report.removed.empty());
  EXPECT_EQ(again->report.removed_temp_files, 0u);
  EXPECT_EQ(again->report.kept_referenced, live.size());
}

TEST(MaintenanceAdminTest, ScheduledRunIsAuditedAsSystem) {
  EscrowFixture f;
  const std::string orphan = PutBlob(f.escrow(), "orphan");
  Age(f.escrow()->blobs().PathFor(orphan));
  MaintenanceAdmin maintenance(f.escrow(), kDayUs);
  auto gc = maintenance.CollectGarbageScheduled();
  ASSERT_TRUE(gc.ok()) << gc.status().ToString();
  EXPECT_EQ(gc->report.removed.size(), 1u);
  std::vector<AuditRow> rows = LastAudit(f.escrow(), 2);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].caller, "system");
  EXPECT_EQ(rows[0].result, "STARTED");
  EXPECT_EQ(rows[1].caller, "system");
  EXPECT_EQ(rows[1].result.rfind("OK removed 1 blobs", 0), 0u) << rows[1].result;
}

TEST(MaintenanceAdminTest, RemovesNothingWhenTheAuditCannotBeWritten) {
  EscrowFixture f;
  const std::string orphan = PutBlob(f.escrow(), "orphan");
  Age(f.escrow()->blobs().PathFor(orphan));
  // Forge the audit head behind the escrow's back: every append now fails.
  {
    auto db = storage::Database::Open(f.dir() + "/escrow/escrow.db");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    ASSERT_TRUE(db->Exec("UPDATE meta SET value = zeroblob(72) WHERE key = 'audit_head'").ok());
  }
  MaintenanceAdmin maintenance(f.escrow(), kDayUs);
  auto gc = maintenance.CollectGarbage(f.Call(Role::kAdmin));
  ASSERT_FALSE(gc.ok());
  EXPECT_EQ(gc.status().code(), StatusCode::kDataLoss) << gc.status().ToString();
  EXPECT_TRUE(fs::exists(f.escrow()->blobs().PathFor(orphan)));
  EXPECT_FALSE(maintenance.CollectGarbageScheduled().ok());
  EXPECT_TRUE(fs::exists(f.escrow()->blobs().PathFor(orphan)));
}

TEST(MaintenanceAdminTest, CancelledCallRemovesNothingAndWritesNoEntry) {
  EscrowFixture f;
  const std::string orphan = PutBlob(f.escrow(), "orphan");
  Age(f.escrow()->blobs().PathFor(orphan));
  const int64_t audits = AuditEntries(f.escrow());
  CallContext call = f.Call(Role::kAdmin);
  call.cancelled = [] { return true; };
  MaintenanceAdmin maintenance(f.escrow(), kDayUs);
  EXPECT_EQ(maintenance.CollectGarbage(call).status().code(), StatusCode::kCancelled);
  EXPECT_TRUE(fs::exists(f.escrow()->blobs().PathFor(orphan)));
  EXPECT_EQ(AuditEntries(f.escrow()), audits);
}

TEST(MaintenanceAdminTest, ConcurrentRunsRemoveEachBlobOnceAndPairTheirEntries) {
  EscrowFixture f;
  std::vector<std::string> orphans;
  for (int i = 0; i < 20; ++i) {
    orphans.push_back(PutBlob(f.escrow(), "orphan " + std::to_string(i)));
    Age(f.escrow()->blobs().PathFor(orphans.back()));
  }
  MaintenanceAdmin maintenance(f.escrow(), kDayUs);
  std::atomic<size_t> removed{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      auto gc = t % 2 == 0 ? maintenance.CollectGarbage(f.Call(Role::kAdmin))
                           : maintenance.CollectGarbageScheduled();
      EXPECT_TRUE(gc.ok()) << gc.status().ToString();
      if (gc.ok()) removed += gc->report.removed.size();
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(removed.load(), orphans.size());
  for (const std::string& h : orphans) EXPECT_FALSE(fs::exists(f.escrow()->blobs().PathFor(h)));
  // Runs are serialised: every STARTED is directly followed by its own result.
  std::vector<AuditRow> rows = LastAudit(f.escrow(), 8);
  ASSERT_EQ(rows.size(), 8u);
  for (size_t i = 0; i < rows.size(); i += 2) {
    EXPECT_EQ(rows[i].result, "STARTED") << i;
    EXPECT_EQ(rows[i + 1].result.rfind("OK removed", 0), 0u) << rows[i + 1].result;
    EXPECT_EQ(rows[i].caller, rows[i + 1].caller) << i;
  }
}

// Waits up to 30 s for `done`; the bound only turns a hang into a failure.
template <typename Pred>
bool Eventually(Pred done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!done()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return true;
}

TEST(PeriodicTaskTest, RunsRepeatedlyAndKeepsGoingAfterAnException) {
  std::atomic<int> calls{0};
  PeriodicTask task(std::chrono::milliseconds(1), [&] {
    if (calls++ == 1) throw std::runtime_error("one bad run");
  });
  EXPECT_TRUE(Eventually([&] { return calls.load() >= 4; }));
  task.Stop();
  const int after_stop = calls.load();
  EXPECT_EQ(task.runs(), after_stop);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(calls.load(), after_stop);  // nothing runs after Stop()
  task.Stop();                          // idempotent
}

TEST(PeriodicTaskTest, StopDoesNotWaitForTheIntervalButForARunningTask) {
  // A long interval: Stop() wakes the thread instead of sleeping it out.
  std::atomic<int> calls{0};
  auto hourly = std::make_unique<PeriodicTask>(std::chrono::hours(1), [&] { ++calls; });
  auto stopped = std::async(std::launch::async, [&] { hourly->Stop(); });
  ASSERT_EQ(stopped.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_EQ(calls.load(), 0);
  EXPECT_EQ(hourly->runs(), 0);

  // A run in progress finishes before Stop() returns.
  std::atomic<bool> started{false}, release{false}, finished{false};
  PeriodicTask slow(std::chrono::milliseconds(1), [&] {
    started = true;
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    finished = true;
  });
  ASSERT_TRUE(Eventually([&] { return started.load(); }));
  slow.RequestStop();  // returns at once although the run is still going
  EXPECT_FALSE(finished.load());
  auto joined = std::async(std::launch::async, [&] { slow.Stop(); });
  release = true;
  ASSERT_EQ(joined.wait_for(std::chrono::seconds(30)), std::future_status::ready);
  EXPECT_TRUE(finished.load());
  EXPECT_EQ(slow.runs(), 1);
}

TEST(GcIntervalConfigTest, DefaultFlagEnvFileAndRange) {
  auto no_env = [](const std::string&) -> std::optional<std::string> { return std::nullopt; };
  auto def = ResolveConfig({}, no_env, std::nullopt);
  ASSERT_TRUE(def.ok()) << def.status().ToString();
  EXPECT_EQ(def->gc_interval_seconds, 3600);

  auto file = ResolveConfig({}, no_env, std::string(R"({"gc_interval_seconds": 600})"));
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->gc_interval_seconds, 600);
  auto env = [](const std::string& name) -> std::optional<std::string> {
    if (name == "POINTMARK_GC_INTERVAL_SECONDS") return "0";
    return std::nullopt;
  };
  auto from_env = ResolveConfig({}, env, std::string(R"({"gc_interval_seconds": 600})"));
  ASSERT_TRUE(from_env.ok());
  EXPECT_EQ(from_env->gc_interval_seconds, 0);  // env beats file; 0 = off is allowed
  auto flag = ResolveConfig({{"gc_interval_seconds", "90"}}, env, std::nullopt);
  ASSERT_TRUE(flag.ok());
  EXPECT_EQ(flag->gc_interval_seconds, 90);  // flag beats env

  auto negative = ResolveConfig({{"gc_interval_seconds", "-1"}}, no_env, std::nullopt);
  ASSERT_FALSE(negative.ok());
  EXPECT_EQ(negative.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(negative.status().message().find("gc_interval_seconds"), std::string::npos)
      << negative.status().message();
  EXPECT_EQ(FlagName("gc_interval_seconds"), "--gc-interval-seconds");
}

}  // namespace
}  // namespace pointmark::server
