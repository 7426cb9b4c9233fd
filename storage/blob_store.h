// Content-addressed blob files: <root>/<hh>/<remaining 62 hex chars>, where the
// name is the lowercase hex SHA-256 of the file's bytes (no header; the layout
// version lives in the database, see docs/storage.md).
//
// Durability protocol of a write: bytes go to <root>/tmp/<random>.tmp, which is
// fsync'ed and closed, renamed into place, and the fan-out directory fsync'ed.
// Only after Commit() returns OK may the caller commit a database row naming
// the blob. A failure at any step leaves no file under the final name (the
// temporary file is removed on a best-effort basis; GC removes leftovers).
//
// Thread safety: BlobStore is thread-safe. A BlobWriter or BlobReader is used
// by one thread at a time and must not outlive its BlobStore.
#pragma once

#include <cstdint>
#include <memory>
#include <shared_mutex>
#include <string>
#include <string_view>
#include <unordered_set>
#include <vector>

#include "base/status.h"
#include "storage/crypto.h"
#include "storage/file_lock.h"
#include "storage/file_system.h"

namespace pointmark::storage {

struct BlobStoreOptions {
  // Directory holding the blobs; created (0700) if missing. Required.
  std::string root;
  // Not owned; must outlive the store. Default: FileSystem::Default().
  FileSystem* fs = nullptr;
  // Several processes write this directory (servers sharing one PostgreSQL
  // escrow). Commit's rename and GC then also take ROOT/GC.lock (flock, shared
  // and exclusive), so that GC in one process never removes a blob another
  // has just renamed into place. Default false (one process: a mutex does it).
  bool shared_between_processes = false;
};

class BlobStore;

// Streams one blob in; see the durability protocol above.
class BlobWriter {
 public:
  ~BlobWriter();  // without a successful Commit(): aborts and removes the temp file
  BlobWriter(const BlobWriter&) = delete;
  BlobWriter& operator=(const BlobWriter&) = delete;

  Status Append(std::string_view chunk);
  // Makes the blob durable under its hash and returns the hash (hex). Writing
  // bytes that already exist as a blob is fine: the file is replaced by an
  // identical one, which also refreshes its mtime (protecting it from GC).
  // After Commit(), successful or not, the writer accepts no more calls.
  Result<std::string> Commit();
  uint64_t size() const { return size_; }

 private:
  friend class BlobStore;
  BlobWriter(BlobStore* store, std::string temp_path, std::unique_ptr<WritableFile> file);
  BlobStore* store_;
  std::string temp_path_;
  std::unique_ptr<WritableFile> file_;  // null once finished
  Sha256Hasher hasher_;
  uint64_t size_ = 0;
  Status error_;  // the first failure; sticky
};

// Streams one blob out and verifies its hash on the way.
// Bytes handed out are unverified until Read() returns 0 (end) with OK: on a
// hash mismatch the final Read() fails with kDataLoss, so a consumer must
// discard what it got unless it reaches the end cleanly.
class BlobReader {
 public:
  // Up to `n` (> 0) bytes; 0 only at the verified end of the blob.
  Result<size_t> Read(char* buf, size_t n);
  const std::string& hash() const { return hash_; }
  uint64_t size() const { return size_; }  // from stat at open time

 private:
  friend class BlobStore;
  BlobReader(std::string hash, uint64_t size, std::unique_ptr<SequentialFile> file)
      : hash_(std::move(hash)), size_(size), file_(std::move(file)) {}
  std::string hash_;
  uint64_t size_;
  std::unique_ptr<SequentialFile> file_;
  Sha256Hasher hasher_;
  bool done_ = false;
};

struct GcReport {
  std::vector<std::string> removed;  // hashes of removed blobs
  uint64_t removed_bytes = 0;
  size_t removed_temp_files = 0;  // stale leftovers of failed writes
  size_t kept_referenced = 0;
  size_t kept_young = 0;  // unreferenced but within the grace period
};

class BlobStore {
 public:
  static Result<std::unique_ptr<BlobStore>> Open(const BlobStoreOptions& options);

  Result<std::unique_ptr<BlobWriter>> NewWriter();
  // One-shot Put of bytes already in memory; returns the hash.
  Result<std::string> Put(std::string_view bytes);

  // kInvalidArgument for a malformed hash, kNotFound if absent.
  Result<std::unique_ptr<BlobReader>> NewReader(const std::string& hash);
  // Reads the whole blob; kDataLoss if the bytes do not hash to `hash`.
  Result<std::string> Get(const std::string& hash);
  // Reads and hashes the blob without keeping it; kDataLoss / kNotFound.
  Status Verify(const std::string& hash);
  Result<bool> Exists(const std::string& hash);

  // Removes every blob whose hash is not in `referenced` and whose mtime is at
  // least `grace_us` before `now_us`, and temp files older than the same bound.
  // The caller computes `referenced` from the database (Escrow::CollectGarbage
  // does). The grace period must exceed the longest time between a writer's
  // Commit() and the commit of the row naming the blob (default in Escrow: 1 day).
  // Concurrent Commit()s are excluded while GC runs, so a blob re-put during GC
  // is either kept (fresh mtime) or re-created after.
  Result<GcReport> CollectGarbage(const std::unordered_set<std::string>& referenced, int64_t now_us,
                                  int64_t grace_us);

  // The final path of `hash` (for diagnostics and tests); no existence check.
  std::string PathFor(const std::string& hash) const;
  const std::string& root() const { return root_; }

 private:
  friend class BlobWriter;
  BlobStore(std::string root, FileSystem* fs) : root_(std::move(root)), fs_(fs) {}
  std::string root_;
  FileSystem* fs_;
  std::shared_mutex gc_mutex_;  // shared: Commit's rename; exclusive: GC
  bool shared_between_processes_ = false;
  // ROOT/GC.lock, taken after gc_mutex_ when shared_between_processes_.
  Result<std::unique_ptr<FileLock>> LockAcrossProcesses(bool shared) const;
};

}  // namespace pointmark::storage
