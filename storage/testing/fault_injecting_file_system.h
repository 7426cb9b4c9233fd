// A FileSystem wrapper that makes chosen operations fail, for crash-safety tests.
//
// Header-only and not part of pointmark_storage's sources: include it from
// tests only. Each Op can be armed to fail (kInternal "injected ...") on its
// n-th call from now on and every call after, until Disarm/DisarmAll.
// Thread-safe.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "storage/file_system.h"

namespace pointmark::storage::testing {

class FaultInjectingFileSystem final : public FileSystem {
 public:
  enum class Op {
    kCreate,
    kAppend,
    kSync,
    kClose,
    kRename,
    kSyncDir,
    kDelete,
    kStat,
    kMkdirs,
    kRead
  };

  // `base` is not owned and must outlive this. Default: FileSystem::Default().
  explicit FaultInjectingFileSystem(FileSystem* base = nullptr)
      : base_(base != nullptr ? base : FileSystem::Default()) {}

  // Fails the `nth` (1-based) call of `op` counted from now, and every later one.
  void FailOn(Op op, int nth = 1) {
    std::lock_guard<std::mutex> lock(mu_);
    armed_[op] = nth;
  }
  void Disarm(Op op) {
    std::lock_guard<std::mutex> lock(mu_);
    armed_.erase(op);
  }
  void DisarmAll() {
    std::lock_guard<std::mutex> lock(mu_);
    armed_.clear();
  }
  // How many calls of `op` were made, failed or not.
  int calls(Op op) {
    std::lock_guard<std::mutex> lock(mu_);
    return calls_[op];
  }

  Result<std::unique_ptr<WritableFile>> NewWritableFile(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit(Op::kCreate, path));
    PM_ASSIGN_OR_RETURN(std::unique_ptr<WritableFile> f, base_->NewWritableFile(path));
    return std::unique_ptr<WritableFile>(new File(this, std::move(f), path));
  }
  Result<std::unique_ptr<SequentialFile>> NewSequentialFile(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit(Op::kRead, path));
    return base_->NewSequentialFile(path);
  }
  Status RenameFile(const std::string& from, const std::string& to) override {
    PM_RETURN_IF_ERROR(Hit(Op::kRename, from));
    return base_->RenameFile(from, to);
  }
  Status SyncDir(const std::string& dir) override {
    PM_RETURN_IF_ERROR(Hit(Op::kSyncDir, dir));
    return base_->SyncDir(dir);
  }
  Status DeleteFile(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit(Op::kDelete, path));
    return base_->DeleteFile(path);
  }
  Result<std::vector<std::string>> ListDir(const std::string& dir) override {
    return base_->ListDir(dir);
  }
  Result<FileInfo> Stat(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit(Op::kStat, path));
    return base_->Stat(path);
  }
  Status CreateDirs(const std::string& path) override {
    PM_RETURN_IF_ERROR(Hit(Op::kMkdirs, path));
    return base_->CreateDirs(path);
  }

 private:
  class File final : public WritableFile {
   public:
    File(FaultInjectingFileSystem* fs, std::unique_ptr<WritableFile> base, std::string path)
        : fs_(fs), base_(std::move(base)), path_(std::move(path)) {}
    Status Append(std::string_view data) override {
      PM_RETURN_IF_ERROR(fs_->Hit(Op::kAppend, path_));
      return base_->Append(data);
    }
    Status Sync() override {
      PM_RETURN_IF_ERROR(fs_->Hit(Op::kSync, path_));
      return base_->Sync();
    }
    Status Close() override {
      // The descriptor is released even when the failure is injected.
      Status injected = fs_->Hit(Op::kClose, path_);
      Status s = base_->Close();
      return injected.ok() ? s : injected;
    }

   private:
    FaultInjectingFileSystem* fs_;
    std::unique_ptr<WritableFile> base_;
    std::string path_;
  };

  Status Hit(Op op, const std::string& path) {
    std::lock_guard<std::mutex> lock(mu_);
    ++calls_[op];
    auto it = armed_.find(op);
    if (it == armed_.end()) return Status::Ok();
    if (it->second > 1) {
      --it->second;
      return Status::Ok();
    }
    return Internal("injected failure of op " + std::to_string(static_cast<int>(op)) + " on " +
                    path);
  }

  FileSystem* base_;
  std::mutex mu_;
  std::map<Op, int> armed_;
  std::map<Op, int> calls_;
};

}  // namespace pointmark::storage::testing
