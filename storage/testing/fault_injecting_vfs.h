// A SQLite VFS that makes chosen writes, fsyncs and truncates fail, for
// fault-injection tests of the escrow's database (the blob store's
// counterpart is fault_injecting_file_system.h).
//
// It wraps the default VFS (unix) under a name of its own; a connection uses
// it when opened with DatabaseOptions::vfs / EscrowOptions::sqlite_vfs set to
// name(). The files stay real files on disk: every call goes to the wrapped
// VFS unless a fault is armed for it, in which case it fails without
// touching the file, as the unix VFS reports EIO (SQLITE_IOERR_WRITE,
// _FSYNC, _TRUNCATE) or, for a write, ENOSPC (SQLITE_FULL).
//
// Counting: every xWrite / xSync / xTruncate of every file opened through
// this VFS (database, WAL, journals) counts, on all connections, so a test can
// run an operation once to count its steps, then fail each step in turn.
//
// Test-only: in pointmark_storage_testing, never in the server. Thread-safe.
// Destroying it unregisters the VFS; every connection using it must be
// closed first.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include "base/status.h"

struct sqlite3_vfs;

namespace pointmark::storage::testing {

class FaultInjectingVfs {
 public:
  enum class Op { kWrite, kSync, kTruncate };
  enum class Fault {
    kIoError,   // EIO: SQLITE_IOERR_WRITE / _FSYNC / _TRUNCATE
    kDiskFull,  // ENOSPC: SQLITE_FULL (what the unix VFS returns for a short write)
  };
  // Which files a count covers (the kind SQLite opened the file as).
  enum class FileKind { kMainDb, kWal, kJournal, kOther };

  // Registers a VFS called `name` (not as the default) over the current
  // default VFS. kAlreadyExists if a VFS of that name is registered.
  static Result<std::unique_ptr<FaultInjectingVfs>> Register(const std::string& name);
  ~FaultInjectingVfs();  // unregisters
  FaultInjectingVfs(const FaultInjectingVfs&) = delete;
  FaultInjectingVfs& operator=(const FaultInjectingVfs&) = delete;

  const std::string& name() const { return name_; }

  // Fails the `nth` (1-based) call of `op` counted from now with `fault`.
  // With `sticky`, every later call of `op` fails too (a disk that stays full
  // or broken) until Disarm(); otherwise only that one call fails.
  void FailOn(Op op, int64_t nth, Fault fault = Fault::kIoError, bool sticky = false);
  void Disarm();

  // With false, an xSync that is not failed returns OK without reaching the
  // disk (no fsync(2)); it is still counted. For sweeps of many trials, which
  // test how failing calls are handled, not the disk: fsync latency would
  // dominate their run time. Default true.
  void SetSyncsReachDisk(bool reach);

  // Calls of `op` made since construction or ResetCounts(), failed or not;
  // optionally only those on files of `kind`.
  int64_t calls(Op op) const;
  int64_t calls(Op op, FileKind kind) const;
  // Calls that were failed on purpose.
  int64_t injected() const;
  void ResetCounts();

 private:
  struct Callbacks;  // the sqlite3_vfs / sqlite3_io_methods functions
  friend struct Callbacks;

  explicit FaultInjectingVfs(std::string name);
  // SQLITE_OK to go ahead, or the error code to return instead.
  int Hit(Op op, FileKind kind);
  bool syncs_reach_disk() const;

  std::string name_;
  std::unique_ptr<sqlite3_vfs> vfs_;
  sqlite3_vfs* base_ = nullptr;

  mutable std::mutex mu_;
  int64_t calls_[3][4] = {};  // [Op][FileKind]
  int64_t injected_ = 0;
  bool armed_ = false;
  Op armed_op_ = Op::kWrite;
  Fault armed_fault_ = Fault::kIoError;
  bool armed_sticky_ = false;
  int64_t countdown_ = 0;  // calls of armed_op_ to let through before failing
  bool failing_ = false;   // sticky and already fired
  bool syncs_reach_disk_ = true;
};

}  // namespace pointmark::storage::testing
