// The filesystem seam of the blob store and master-key loading.
//
// Production uses FileSystem::Default() (POSIX). Tests wrap it with
// storage/testing/fault_injecting_file_system.h to make chosen calls fail.
// Times are microseconds since the Unix epoch. Implementations must be
// thread-safe; a file object (WritableFile, SequentialFile) is used by one
// thread at a time.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"

namespace pointmark::storage {

class WritableFile {
 public:
  virtual ~WritableFile() = default;  // closes without syncing if Close() was not called
  virtual Status Append(std::string_view data) = 0;
  virtual Status Sync() = 0;  // fsync: data and metadata durable
  virtual Status Close() = 0;
};

class SequentialFile {
 public:
  virtual ~SequentialFile() = default;
  // Reads up to `n` bytes into `buf`; returns 0 only at end of file.
  virtual Result<size_t> Read(char* buf, size_t n) = 0;
};

struct FileInfo {
  uint64_t size = 0;
  int64_t mtime_us = 0;
  bool is_directory = false;
};

class FileSystem {
 public:
  virtual ~FileSystem() = default;

  // The POSIX implementation; lives for the whole process, never null.
  static FileSystem* Default();

  // Creates a new file (mode 0600); kAlreadyExists if `path` exists.
  virtual Result<std::unique_ptr<WritableFile>> NewWritableFile(const std::string& path) = 0;
  // kNotFound if `path` does not exist.
  virtual Result<std::unique_ptr<SequentialFile>> NewSequentialFile(const std::string& path) = 0;
  // Atomic rename(2); replaces `to` if it exists.
  virtual Status RenameFile(const std::string& from, const std::string& to) = 0;
  // fsync of a directory, making renames and unlinks inside it durable.
  virtual Status SyncDir(const std::string& dir) = 0;
  // kNotFound if `path` does not exist.
  virtual Status DeleteFile(const std::string& path) = 0;
  // Entry names (not paths) in `dir`, without "." and "..", in no particular order.
  virtual Result<std::vector<std::string>> ListDir(const std::string& dir) = 0;
  // kNotFound if `path` does not exist.
  virtual Result<FileInfo> Stat(const std::string& path) = 0;
  // mkdir -p with mode 0700 for created components; OK if it already exists.
  virtual Status CreateDirs(const std::string& path) = 0;
};

// Reads a whole file through `fs`.
Result<std::string> ReadFileToString(FileSystem& fs, const std::string& path);

}  // namespace pointmark::storage
