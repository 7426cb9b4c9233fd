// An exclusive advisory lock on a file (flock), held for the object's
// lifetime: the escrow holds one on DATA_DIR/LOCK so that two processes (two
// servers, or a server and an offline admin command) never open one escrow.
//
// Thread safety: a FileLock is not shared; Acquire may be called from any
// thread. Two Acquire calls on one path conflict even within one process.
#pragma once

#include <memory>
#include <string>

#include "base/status.h"

namespace pointmark::storage {

class FileLock {
 public:
  // Creates `path` (mode 0600) if missing and locks it without waiting;
  // kFailedPrecondition naming the path when another holder has it.
  static Result<std::unique_ptr<FileLock>> Acquire(const std::string& path);
  // Waits for the lock instead: shared (many holders) or exclusive. For locks
  // that several processes take briefly (the blob store's GC lock).
  static Result<std::unique_ptr<FileLock>> Wait(const std::string& path, bool shared);
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  explicit FileLock(int fd) : fd_(fd) {}
  int fd_;
};

}  // namespace pointmark::storage
