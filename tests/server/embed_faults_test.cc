// Faults at every step of one Embed (issue 14): each write, fsync and ENOSPC
// of SQLite (through the fault-injecting VFS, on the real escrow.db) and of
// the blob store (the fault-injecting FileSystem) is failed in turn. For each
// fault:
//   (a) the Embed fails with a status naming the cause, or succeeds;
//   (b) after the escrow is closed and reopened from disk, the asset
//       acknowledged before the fault is whole: its row, every blob it names,
//       the database's integrity and the audit chain up to its anchor;
//   (c) the same escrow object, fault cleared, takes the client's retry of
//       the Embed (same external id, same bytes), which succeeds;
//   (d) an Embed that succeeded despite the fault is whole after reopen too,
//       and the retry returned that very asset.
// (b) and (d) are checked twice: on the directory after the retry and a clean
// close, and on a copy taken right after the fault (what a crash would leave),
// which must hold exactly the acknowledged assets.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <set>

#include "core/record_io.h"
#include "server/embed_service.h"
#include "server_test_util.h"
#include "storage/testing/fault_injecting_file_system.h"
#include "storage/testing/fault_injecting_vfs.h"

namespace pointmark::server {
namespace {

using storage::testing::FaultInjectingFileSystem;
using storage::testing::FaultInjectingVfs;
using testing::SmoothSurfacePly;
using testing::TempDir;
using FsOp = FaultInjectingFileSystem::Op;
using VfsOp = FaultInjectingVfs::Op;

// A full disk under the blob store: from the nth call on that can need space
// (create, write, fsync, close, rename, mkdir), each fails with the status
// the POSIX file system gives for ENOSPC, until Disarm(): a disk stays full.
// With `real_syncs` false, fsyncs that do not fail skip fsync(2) (see
// FaultInjectingVfs::SetSyncsReachDisk: the sweep tests the code, not the disk).
class DiskFullFileSystem final : public storage::FileSystem {
 public:
  DiskFullFileSystem(storage::FileSystem* base, bool real_syncs)
      : base_(base), real_syncs_(real_syncs) {}

  void FailFrom(int nth) {
    std::lock_guard<std::mutex> lock(mu_);
    armed_ = true;
    countdown_ = nth;
  }
  void Disarm() {
    std::lock_guard<std::mutex> lock(mu_);
    armed_ = false;
  }
  int calls() {
    std::lock_guard<std::mutex> lock(mu_);
    return calls_;
  }
  int injected() {
    std::lock_guard<std::mutex> lock(mu_);
    return injected_;
  }

  Result<std::unique_ptr<storage::WritableFile>> NewWritableFile(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit("create", path));
    PM_ASSIGN_OR_RETURN(std::unique_ptr<storage::WritableFile> f, base_->NewWritableFile(path));
    return std::unique_ptr<storage::WritableFile>(new File(this, std::move(f), path));
  }
  Result<std::unique_ptr<storage::SequentialFile>> NewSequentialFile(
      const std::string& path) override {
    return base_->NewSequentialFile(path);
  }
  Status RenameFile(const std::string& from, const std::string& to) override {
    PM_RETURN_IF_ERROR(Hit("rename", from + " -> " + to));
    return base_->RenameFile(from, to);
  }
  Status SyncDir(const std::string& dir) override {
    return real_syncs_ ? base_->SyncDir(dir) : Status::Ok();
  }
  Status DeleteFile(const std::string& path) override { return base_->DeleteFile(path); }
  Result<std::vector<std::string>> ListDir(const std::string& dir) override {
    return base_->ListDir(dir);
  }
  Result<storage::FileInfo> Stat(const std::string& path) override { return base_->Stat(path); }
  Status CreateDirs(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit("mkdir", path));
    return base_->CreateDirs(path);
  }

 private:
  class File final : public storage::WritableFile {
   public:
    File(DiskFullFileSystem* fs, std::unique_ptr<storage::WritableFile> base, std::string path)
        : fs_(fs), base_(std::move(base)), path_(std::move(path)) {}
    Status Append(std::string_view data) override {
      PM_RETURN_IF_ERROR(fs_->Hit("write", path_));
      return base_->Append(data);
    }
    Status Sync() override {
      PM_RETURN_IF_ERROR(fs_->Hit("fsync", path_));
      return fs_->real_syncs_ ? base_->Sync() : Status::Ok();
    }
    Status Close() override {
      Status injected = fs_->Hit("close", path_);
      Status s = base_->Close();  // the descriptor is released either way
      return injected.ok() ? s : injected;
    }

   private:
    DiskFullFileSystem* fs_;
    std::unique_ptr<storage::WritableFile> base_;
    std::string path_;
  };

  Status Hit(std::string_view op, const std::string& path) {
    std::lock_guard<std::mutex> lock(mu_);
    ++calls_;
    if (!armed_) return Status::Ok();
    if (countdown_ > 1) {
      --countdown_;
      return Status::Ok();
    }
    ++injected_;
    return ResourceExhausted(std::string(op) + " " + path + ": No space left on device");
  }

  storage::FileSystem* base_;
  const bool real_syncs_;
  std::mutex mu_;
  bool armed_ = false;
  int countdown_ = 0;
  int calls_ = 0;
  int injected_ = 0;
};

// Small enough for a sweep of a few hundred Embeds: 8 bits, 240 points a
// patch, so 600 points make two patches (two eigenvector-cache blobs).
constexpr int kPoints = 600;
WatermarkParams TinyParams() {
  WatermarkParams p;
  p.bits = 8;
  p.chip_rate = 3;
  p.freq_usage = 10;
  return p;
}

ServiceOptions Options() {
  ServiceOptions o;
  o.max_points = 5000;
  o.core_threads = 2;  // as in the server: the cache blobs are written from two workers
  // The same nonce for every Embed: each trial then writes the same blobs, so
  // the step counts of the clean run hold for the faulted ones (a random
  // marked-blob name may or may not find its fan-out directory present).
  o.copy_nonce = [] { return CopyNonce{42}; };
  return o;
}

EmbedRequestData Request(const std::string& external_id) {
  EmbedRequestData r;
  r.name = "surface.ply";
  r.external_id = external_id;
  r.params = TinyParams();
  return r;
}

// One VFS for the whole binary: registration is process-global.
FaultInjectingVfs& Vfs() {
  static FaultInjectingVfs* vfs = [] {
    Result<std::unique_ptr<FaultInjectingVfs>> v = FaultInjectingVfs::Register("pm-embed-faults");
    if (!v.ok()) {
      std::fprintf(stderr, "cannot register the test VFS: %s\n", v.status().ToString().c_str());
      std::abort();
    }
    return std::move(v).value().release();
  }();
  return *vfs;
}

Result<std::unique_ptr<storage::Escrow>> OpenEscrow(const std::string& data_dir,
                                                    storage::FileSystem* fs = nullptr,
                                                    const std::string& vfs = "") {
  PM_ASSIGN_OR_RETURN(storage::MasterKey master,
                      storage::MasterKey::FromBytes(std::string(32, '\x5a')));
  storage::EscrowOptions options;
  options.data_dir = data_dir;
  options.fs = fs;
  options.sqlite_vfs = vfs;
  return storage::Escrow::Open(options, master);
}

// The escrow every trial starts from, built once: key "default", a pipeline
// token, and one acknowledged asset. Each trial copies the closed directory.
struct Template {
  TempDir dir;
  std::string data_dir;
  storage::Principal pipeline;
  std::string token;
  storage::Asset acknowledged;
  std::string acknowledged_marked;
  storage::AuditHead head;  // after the acknowledged Embed: an anchor no trial may roll back
  std::string upload;       // what each trial's Embed sends
};

std::unique_ptr<const Template> BuildTemplate() {
  auto t = std::make_unique<Template>();
  t->data_dir = t->dir.path() + "/escrow";
  t->upload = SmoothSurfacePly(kPoints, 12);
  Result<std::unique_ptr<storage::Escrow>> escrow = OpenEscrow(t->data_dir);
  EXPECT_TRUE(escrow.ok()) << escrow.status().ToString();
  if (!escrow.ok()) return nullptr;
  Status s = (*escrow)->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.keys().Create("default").status());
    PM_ASSIGN_OR_RETURN(storage::NewToken token,
                        tx.tokens().Create("pipeline", storage::Role::kPipeline));
    t->pipeline = {token.info.id, storage::Role::kPipeline};
    t->token = token.token;
    return tx.audit().Append({"test", "Setup", "default:1", "OK"}).status();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  WorkLimiter limiter(2);
  EmbedService service(escrow->get(), &limiter, Options());
  CallContext call;
  call.caller = t->pipeline;
  Result<EmbedOutcome> out =
      service.Embed(call, Request("acknowledged"), SmoothSurfacePly(kPoints, 11));
  EXPECT_TRUE(out.ok()) << out.status().ToString();
  Result<storage::AuditHead> head = (*escrow)->AuditHeadNow();
  EXPECT_TRUE(head.ok()) << head.status().ToString();
  if (!s.ok() || !out.ok() || !head.ok()) return nullptr;
  t->acknowledged = out->asset.asset;
  t->acknowledged_marked = out->marked_bytes;
  t->head = *head;
  return t;
}

// Built on first use, removed (with its directory) at exit.
const Template* GetTemplate() {
  static const std::unique_ptr<const Template> t = BuildTemplate();
  return t.get();
}

// What one clean Embed does to storage.
struct Steps {
  int64_t sqlite[3] = {};  // by VfsOp: writes, fsyncs, truncates
  std::map<FsOp, int> fs;  // blob store calls by op
  int may_need_space = 0;  // blob store calls a full disk can fail
};

// One fault and what a failed Embed must then say.
struct Fault {
  std::string what;
  std::function<void()> arm;  // run just before the Embed
  StatusCode code;
  std::string words;  // in the message
};

struct Tally {
  int trials = 0;
  int failed = 0;     // the Embed returned the fault's error
  int succeeded = 0;  // the Embed returned OK despite it (then checked whole)
  int retries_reused = 0;
  int replayed_after_crash = 0;  // failed "outcome unknown", present in the crash image
};

class EmbedFaultsTest : public ::testing::Test {
 protected:
  EmbedFaultsTest() : tmpl_(GetTemplate()), vfs_(Vfs()) {
    Disarm();
    vfs_.SetSyncsReachDisk(false);  // a few hundred Embeds; see DiskFullFileSystem
  }
  ~EmbedFaultsTest() override {
    Disarm();
    vfs_.SetSyncsReachDisk(true);
  }

  void Disarm() {
    vfs_.Disarm();
    faults_.DisarmAll();
    full_.Disarm();
  }

  // One trial: a copy of the template, `fault` armed for one Embed, then
  // checks (a)-(d). `steps`, if given, receives what the Embed did.
  void RunTrial(const Fault& fault, Tally* tally, Steps* steps = nullptr) {
    SCOPED_TRACE(fault.what);
    TempDir dir;
    const std::string data_dir = dir.path() + "/escrow";
    std::filesystem::copy(tmpl_->data_dir, data_dir, std::filesystem::copy_options::recursive);
    const std::string crash_image = dir.path() + "/crash-image";
    std::vector<std::string> crash_ids = {tmpl_->acknowledged.id};
    bool maybe_in_image = false;
    std::string retry_id;
    {
      Result<std::unique_ptr<storage::Escrow>> opened = OpenEscrow(data_dir, &faults_, vfs_.name());
      ASSERT_TRUE(opened.ok()) << opened.status().ToString();
      storage::Escrow& escrow = **opened;
      WorkLimiter limiter(2);
      EmbedService service(&escrow, &limiter, Options());
      CallContext call;
      call.caller = tmpl_->pipeline;

      std::map<FsOp, int> fs_before;
      for (FsOp op : kFsOps) fs_before[op] = faults_.calls(op);
      const int space_before = full_.calls();
      vfs_.ResetCounts();
      fault.arm();
      Result<EmbedOutcome> faulted = service.Embed(call, Request("faulted"), tmpl_->upload);
      Disarm();
      if (steps != nullptr) {
        for (VfsOp op : {VfsOp::kWrite, VfsOp::kSync, VfsOp::kTruncate}) {
          steps->sqlite[static_cast<int>(op)] = vfs_.calls(op);
        }
        for (FsOp op : kFsOps) steps->fs[op] = faults_.calls(op) - fs_before[op];
        steps->may_need_space = full_.calls() - space_before;
      }
      ++tally->trials;

      // (a) a clear error, or success.
      if (faulted.ok()) {
        ++tally->succeeded;
      } else {
        ++tally->failed;
        EXPECT_EQ(faulted.status().code(), fault.code) << faulted.status().ToString();
        EXPECT_NE(faulted.status().message().find(fault.words), std::string::npos)
            << faulted.status().ToString();
      }

      // What a crash right after the fault would leave: the files as they are
      // now, between calls. Only what was acknowledged may be in it.
      std::filesystem::copy(data_dir, crash_image, std::filesystem::copy_options::recursive);
      if (faulted.ok()) crash_ids.push_back(faulted->asset.asset.id);
      // A commit whose WAL fsync failed said its outcome is unknown: recovery
      // may replay it, and then that asset must be whole.
      maybe_in_image = !faulted.ok() && faulted.status().message().find(
                                            storage::kCommitOutcomeUnknown) != std::string::npos;

      // (c) the server keeps serving: authentication, the client's retry, the audit chain.
      Result<storage::Principal> who = escrow.Authenticate(tmpl_->token);
      ASSERT_TRUE(who.ok()) << who.status().ToString();
      EXPECT_EQ(who->token_id, tmpl_->pipeline.token_id);
      Result<EmbedOutcome> retry = service.Embed(call, Request("faulted"), tmpl_->upload);
      ASSERT_TRUE(retry.ok()) << retry.status().ToString();
      retry_id = retry->asset.asset.id;
      if (retry->reused) ++tally->retries_reused;
      if (faulted.ok()) {
        // (d) the retry finds the asset the faulted call stored.
        EXPECT_TRUE(retry->reused);
        EXPECT_EQ(retry_id, faulted->asset.asset.id);
        EXPECT_EQ(retry->marked_bytes, faulted->marked_bytes);
      }
      Result<CloudFile> marked = CloudFile::Parse(retry->marked_bytes, CloudFormat::kPly);
      ASSERT_TRUE(marked.ok()) << marked.status().ToString();
      EXPECT_EQ(marked->cloud().size(), kPoints);
      Result<storage::AuditVerification> live = escrow.VerifyAuditLog(tmpl_->head);
      ASSERT_TRUE(live.ok()) << live.status().ToString();
      EXPECT_TRUE(live->ok) << live->reason;
    }
    // (b), (d): what is on disk, through a fresh escrow with nothing armed (the
    // VFS only passes calls through, without the fsyncs: see SetSyncsReachDisk).
    CheckReopened(data_dir, {tmpl_->acknowledged.id, retry_id});
    {
      SCOPED_TRACE("crash image taken after the fault");
      if (CheckReopened(crash_image, crash_ids, maybe_in_image ? "faulted" : nullptr)) {
        ++tally->replayed_after_crash;
      }
    }
  }

  // The reopened escrow holds exactly `ids`, or those and one more asset
  // under the external id `maybe` when given (returns true then); each asset
  // whole, the acknowledged one unchanged; integrity and the audit chain hold.
  bool CheckReopened(const std::string& data_dir, const std::vector<std::string>& ids,
                     const char* maybe = nullptr) {
    bool extra = false;
    CheckReopened(data_dir, ids, maybe, &extra);
    return extra;
  }
  void CheckReopened(const std::string& data_dir, std::vector<std::string> ids, const char* maybe,
                     bool* extra) {
    Result<std::unique_ptr<storage::Escrow>> opened = OpenEscrow(data_dir, nullptr, vfs_.name());
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    storage::Escrow& escrow = **opened;
    std::vector<std::string> stored;
    std::vector<std::pair<storage::Asset, size_t>> assets;  // with its cache rows
    std::vector<std::string> referenced;
    Status s = escrow.WithReadTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(std::string integrity, tx.db().QueryText("PRAGMA integrity_check"));
      EXPECT_EQ(integrity, "ok");
      PM_ASSIGN_OR_RETURN(int64_t orphans,
                          tx.db().QueryInt64("SELECT COUNT(*) FROM pragma_foreign_key_check"));
      EXPECT_EQ(orphans, 0);
      PM_ASSIGN_OR_RETURN(storage::Statement st,
                          tx.db().Prepare("SELECT id FROM assets ORDER BY seq"));
      while (true) {
        PM_ASSIGN_OR_RETURN(bool row, st.Step());
        if (!row) break;
        stored.push_back(st.ColumnText(0));
      }
      for (const std::string& id : stored) {
        PM_ASSIGN_OR_RETURN(storage::Asset a, tx.assets().Get(id));
        // All of an Embed's rows commit together: its cache rows, features, audit entry.
        PM_ASSIGN_OR_RETURN(std::vector<storage::PatchCacheEntry> cache,
                            tx.assets().ListPatchCache(id));
        PM_ASSIGN_OR_RETURN(
            std::optional<std::string> features,
            tx.assets().GetDerived(id, storage::DerivedKind::kRegistrationFeatures));
        EXPECT_TRUE(features.has_value()) << id;
        PM_ASSIGN_OR_RETURN(storage::Statement audit,
                            tx.db().Prepare("SELECT COUNT(*) FROM audit_log WHERE rpc = 'Embed' "
                                            "AND object = ?1 AND result = 'OK'"));
        audit.Bind(1, id);
        PM_ASSIGN_OR_RETURN(bool row, audit.Step());
        EXPECT_TRUE(row && audit.ColumnInt64(0) == 1) << id;
        assets.emplace_back(std::move(a), cache.size());
      }
      PM_ASSIGN_OR_RETURN(referenced, tx.assets().ReferencedBlobs());
      return Status::Ok();
    });
    ASSERT_TRUE(s.ok()) << s.ToString();
    if (maybe != nullptr && stored.size() == ids.size() + 1 &&
        assets.back().first.external_id == std::optional<std::string>(maybe)) {
      *extra = true;
      ids.push_back(stored.back());
    }
    EXPECT_EQ(stored, ids);

    for (const auto& [a, cache_rows] : assets) {
      Result<std::string> record_bytes = escrow.blobs().Get(a.record_blob);
      ASSERT_TRUE(record_bytes.ok()) << record_bytes.status().ToString();
      Result<EmbedRecord> record = ParseRecord(*record_bytes);
      ASSERT_TRUE(record.ok()) << record.status().ToString();
      EXPECT_EQ(record->point_count, kPoints);
      EXPECT_EQ(cache_rows, record->patches.size()) << a.id;  // one cache row per patch
      if (a.id == tmpl_->acknowledged.id) {
        const storage::Asset& want = tmpl_->acknowledged;
        EXPECT_EQ(a.external_id, want.external_id);
        EXPECT_EQ(a.original_blob, want.original_blob);
        EXPECT_EQ(a.marked_blob, want.marked_blob);
        EXPECT_EQ(a.record_blob, want.record_blob);
        Result<std::string> marked = escrow.blobs().Get(a.marked_blob);
        ASSERT_TRUE(marked.ok()) << marked.status().ToString();
        EXPECT_EQ(*marked, tmpl_->acknowledged_marked);
      }
    }
    // Every blob any row names is there and hashes to its name.
    for (const std::string& hash : referenced) {
      Status v = escrow.blobs().Verify(hash);
      EXPECT_TRUE(v.ok()) << hash << ": " << v.ToString();
    }
    Result<storage::AuditVerification> audit = escrow.VerifyAuditLog(tmpl_->head);
    ASSERT_TRUE(audit.ok()) << audit.status().ToString();
    EXPECT_TRUE(audit->ok) << audit->reason;
  }

  // A fault-free trial: checks the harness itself and counts the steps.
  Steps CountSteps(Tally* tally) {
    Steps steps;
    RunTrial({"no fault", [] {}, StatusCode::kOk, ""}, tally, &steps);
    EXPECT_EQ(tally->succeeded, 1);
    EXPECT_EQ(tally->retries_reused, 1);
    EXPECT_EQ(vfs_.injected(), 0);
    return steps;
  }

  static void Print(const std::string& line) { std::printf("%s\n", line.c_str()); }

  static constexpr FsOp kFsOps[] = {FsOp::kCreate, FsOp::kAppend,  FsOp::kSync,   FsOp::kClose,
                                    FsOp::kRename, FsOp::kSyncDir, FsOp::kDelete, FsOp::kStat,
                                    FsOp::kMkdirs, FsOp::kRead};
  static std::string FsOpName(FsOp op) {
    static const char* const kNames[] = {"create",    "write",  "fsync", "close", "rename",
                                         "fsync dir", "delete", "stat",  "mkdir", "open for read"};
    return kNames[static_cast<int>(op)];
  }

  const Template* tmpl_;
  FaultInjectingVfs& vfs_;
  DiskFullFileSystem full_{storage::FileSystem::Default(), /*real_syncs=*/false};
  FaultInjectingFileSystem faults_{&full_};
};

TEST_F(EmbedFaultsTest, EverySqliteWriteFsyncAndDiskFullOfAnEmbed) {
  ASSERT_NE(tmpl_, nullptr);
  Tally clean;
  const Steps steps = CountSteps(&clean);
  const int64_t writes = steps.sqlite[static_cast<int>(VfsOp::kWrite)];
  const int64_t syncs = steps.sqlite[static_cast<int>(VfsOp::kSync)];
  const int64_t truncates = steps.sqlite[static_cast<int>(VfsOp::kTruncate)];
  ASSERT_GT(writes, 0);
  ASSERT_GT(syncs, 0);

  struct Sweep {
    const char* name;
    VfsOp op;
    FaultInjectingVfs::Fault fault;
    bool sticky;
    int64_t steps;
    StatusCode code;
    const char* words;
  };
  using F = FaultInjectingVfs::Fault;
  const Sweep sweeps[] = {
      {"write EIO", VfsOp::kWrite, F::kIoError, false, writes, StatusCode::kInternal,
       "disk I/O error"},
      {"write ENOSPC (disk stays full)", VfsOp::kWrite, F::kDiskFull, true, writes,
       StatusCode::kResourceExhausted, "database or disk is full"},
      {"fsync EIO", VfsOp::kSync, F::kIoError, false, syncs, StatusCode::kInternal,
       "disk I/O error"},
      {"truncate EIO", VfsOp::kTruncate, F::kIoError, false, truncates, StatusCode::kInternal,
       "disk I/O error"},
  };
  int64_t faults = 0;
  for (const Sweep& sweep : sweeps) {
    Tally tally;
    int64_t injected = 0;
    for (int64_t k = 1; k <= sweep.steps; ++k) {
      RunTrial(
          {std::string("SQLite ") + sweep.name + " at step " + std::to_string(k),
           [&] { vfs_.FailOn(sweep.op, k, sweep.fault, sweep.sticky); }, sweep.code, sweep.words},
          &tally);
      // The trial reset the counts before arming; the retry ran disarmed.
      EXPECT_GT(vfs_.injected(), 0) << sweep.name << " step " << k << " never fired";
      injected += vfs_.injected() > 0 ? 1 : 0;
      if (HasFatalFailure()) return;
    }
    faults += injected;
    Print("SQLite " + std::string(sweep.name) + ": " + std::to_string(sweep.steps) +
          " steps per Embed, " + std::to_string(injected) +
          " faulted Embeds: " + std::to_string(tally.failed) + " failed cleanly, " +
          std::to_string(tally.succeeded) + " succeeded; " + std::to_string(tally.retries_reused) +
          " retries reused the asset; " + std::to_string(tally.replayed_after_crash) +
          " failed with outcome unknown and were in the crash image");
  }
  Print("SQLite: " + std::to_string(writes) + " writes, " + std::to_string(syncs) + " fsyncs, " +
        std::to_string(truncates) + " truncates per Embed; " + std::to_string(faults) +
        " faults injected, all clean");
}

TEST_F(EmbedFaultsTest, EveryBlobStoreStepOfAnEmbed) {
  ASSERT_NE(tmpl_, nullptr);
  Tally clean;
  const Steps steps = CountSteps(&clean);
  ASSERT_GT(steps.fs.at(FsOp::kAppend), 0);
  ASSERT_GT(steps.fs.at(FsOp::kSync), 0);
  int faults = 0;
  std::string per_op;
  for (FsOp op : kFsOps) {
    const int n = steps.fs.at(op);
    if (n == 0) continue;
    Tally tally;
    for (int k = 1; k <= n; ++k) {
      Steps seen;
      RunTrial({"blob " + FsOpName(op) + " at step " + std::to_string(k),
                [&] { faults_.FailOn(op, k); }, StatusCode::kInternal, "injected failure"},
               &tally, &seen);
      EXPECT_GE(seen.fs[op], k) << FsOpName(op) << " step " << k << " never fired";
      if (HasFatalFailure()) return;
    }
    faults += n;
    per_op += " " + FsOpName(op) + " " + std::to_string(n) + " (" + std::to_string(tally.failed) +
              " failed, " + std::to_string(tally.succeeded) + " ok);";
  }
  Print("blob store: per Embed" + per_op + " " + std::to_string(faults) +
        " faults injected, all clean");
}

TEST_F(EmbedFaultsTest, EveryBlobStoreDiskFullOfAnEmbed) {
  ASSERT_NE(tmpl_, nullptr);
  Tally clean;
  const Steps steps = CountSteps(&clean);
  ASSERT_GT(steps.may_need_space, 0);
  Tally tally;
  for (int k = 1; k <= steps.may_need_space; ++k) {
    const int before = full_.injected();
    RunTrial({"blob ENOSPC from step " + std::to_string(k), [&] { full_.FailFrom(k); },
              StatusCode::kResourceExhausted, "No space left on device"},
             &tally);
    EXPECT_GT(full_.injected(), before) << "step " << k << " never fired";
    if (HasFatalFailure()) return;
  }
  Print("blob store ENOSPC: " + std::to_string(steps.may_need_space) +
        " calls per Embed can need space; " + std::to_string(tally.trials) + " faulted Embeds: " +
        std::to_string(tally.failed) + " failed cleanly, " + std::to_string(tally.succeeded) +
        " succeeded; " + std::to_string(tally.retries_reused) + " retries reused the asset");
}

}  // namespace
}  // namespace pointmark::server
