#include "storage/blob_store.h"

#include <mutex>

namespace pointmark::storage {
namespace {

constexpr char kTempDir[] = "tmp";
constexpr char kTempSuffix[] = ".tmp";
constexpr char kGcLockFile[] = "GC.lock";
constexpr size_t kReadChunk = 1 << 16;

Status CheckHash(const std::string& hash) {
  if (!IsSha256Hex(hash)) {
    return InvalidArgument("blob hash must be 64 lowercase hex characters, got '" +
                           hash.substr(0, 80) + "'");
  }
  return Status::Ok();
}

bool IsHexName(const std::string& s, size_t len) {
  return s.size() == len && IsSha256Hex(s + std::string(64 - len, '0'));
}

}  // namespace

// ---------------------------------------------------------------- BlobWriter

BlobWriter::BlobWriter(BlobStore* store, std::string temp_path, std::unique_ptr<WritableFile> file)
    : store_(store), temp_path_(std::move(temp_path)), file_(std::move(file)) {}

BlobWriter::~BlobWriter() {
  if (file_ != nullptr) {
    (void)file_->Close();
    file_.reset();
    (void)store_->fs_->DeleteFile(temp_path_);
  }
}

Status BlobWriter::Append(std::string_view chunk) {
  if (file_ == nullptr) return FailedPrecondition("BlobWriter already committed");
  if (!error_.ok()) return error_;
  Status s = file_->Append(chunk);
  if (!s.ok()) {
    error_ = s.WithContext("blob write");
    return error_;
  }
  hasher_.Update(chunk);
  size_ += chunk.size();
  return Status::Ok();
}

Result<std::string> BlobWriter::Commit() {
  if (file_ == nullptr) return FailedPrecondition("BlobWriter already committed");
  std::unique_ptr<WritableFile> file = std::move(file_);
  FileSystem& fs = *store_->fs_;
  Status s = error_;
  if (s.ok()) s = file->Sync().WithContext("blob fsync");
  if (s.ok()) s = file->Close().WithContext("blob close");
  if (!s.ok()) {
    (void)file->Close();
    (void)fs.DeleteFile(temp_path_);
    return s;
  }
  file.reset();

  const std::string hash = HexEncode(hasher_.Finish());
  const std::string dir = store_->root_ + "/" + hash.substr(0, 2);
  const std::string final_path = store_->PathFor(hash);
  {
    std::shared_lock<std::shared_mutex> gc_guard(store_->gc_mutex_);
    Result<std::unique_ptr<FileLock>> gc_file_guard = store_->LockAcrossProcesses(true);
    if (!gc_file_guard.ok()) {
      (void)fs.DeleteFile(temp_path_);
      return gc_file_guard.status();
    }
    if (Result<FileInfo> info = fs.Stat(dir); !info.ok()) {
      s = fs.CreateDirs(dir);
      // A new fan-out directory must itself be durable in the root before a
      // rename into it is worth anything.
      if (s.ok()) s = fs.SyncDir(store_->root_).WithContext("blob fsync root");
    }
    if (s.ok()) s = fs.RenameFile(temp_path_, final_path).WithContext("blob rename");
    if (!s.ok()) {
      (void)fs.DeleteFile(temp_path_);
      return s;
    }
    // On failure the blob stays: the name may be another asset's blob that
    // already existed (content-addressed), or a concurrent writer's. If no row
    // comes to name it, GC removes it after the grace period.
    PM_RETURN_IF_ERROR(fs.SyncDir(dir).WithContext("blob fsync directory"));
  }
  return hash;
}

// ---------------------------------------------------------------- BlobReader

Result<size_t> BlobReader::Read(char* buf, size_t n) {
  if (n == 0) return InvalidArgument("BlobReader::Read needs a buffer of at least 1 byte");
  if (done_) return size_t{0};
  PM_ASSIGN_OR_RETURN(size_t got, file_->Read(buf, n));
  if (got > 0) {
    hasher_.Update(std::string_view(buf, got));
    return got;
  }
  done_ = true;
  const std::string actual = HexEncode(hasher_.Finish());
  if (actual != hash_) {
    return DataLoss("blob " + hash_ + " is corrupt: its bytes hash to " + actual);
  }
  return size_t{0};
}

// ---------------------------------------------------------------- BlobStore

Result<std::unique_ptr<BlobStore>> BlobStore::Open(const BlobStoreOptions& options) {
  if (options.root.empty()) return InvalidArgument("BlobStoreOptions.root is empty");
  FileSystem* fs = options.fs != nullptr ? options.fs : FileSystem::Default();
  std::string root = options.root;
  while (root.size() > 1 && root.back() == '/') root.pop_back();
  PM_RETURN_IF_ERROR(fs->CreateDirs(root + "/" + kTempDir));
  std::unique_ptr<BlobStore> store(new BlobStore(std::move(root), fs));
  store->shared_between_processes_ = options.shared_between_processes;
  return store;
}

Result<std::unique_ptr<FileLock>> BlobStore::LockAcrossProcesses(bool shared) const {
  if (!shared_between_processes_) return std::unique_ptr<FileLock>();
  return FileLock::Wait(root_ + "/" + kGcLockFile, shared);
}

std::string BlobStore::PathFor(const std::string& hash) const {
  if (hash.size() < 3) return root_ + "/" + hash;
  return root_ + "/" + hash.substr(0, 2) + "/" + hash.substr(2);
}

Result<std::unique_ptr<BlobWriter>> BlobStore::NewWriter() {
  PM_ASSIGN_OR_RETURN(std::string nonce, RandomBytes(12));
  std::string temp = root_ + "/" + kTempDir + "/" + HexEncode(nonce) + kTempSuffix;
  PM_ASSIGN_OR_RETURN(std::unique_ptr<WritableFile> file, fs_->NewWritableFile(temp));
  return std::unique_ptr<BlobWriter>(new BlobWriter(this, std::move(temp), std::move(file)));
}

Result<std::string> BlobStore::Put(std::string_view bytes) {
  PM_ASSIGN_OR_RETURN(std::unique_ptr<BlobWriter> w, NewWriter());
  PM_RETURN_IF_ERROR(w->Append(bytes));
  return w->Commit();
}

Result<std::unique_ptr<BlobReader>> BlobStore::NewReader(const std::string& hash) {
  PM_RETURN_IF_ERROR(CheckHash(hash));
  const std::string path = PathFor(hash);
  Result<FileInfo> info = fs_->Stat(path);
  if (!info.ok()) {
    if (info.status().code() == StatusCode::kNotFound)
      return NotFound("blob " + hash + " not found");
    return info.status();
  }
  PM_ASSIGN_OR_RETURN(std::unique_ptr<SequentialFile> file, fs_->NewSequentialFile(path));
  return std::unique_ptr<BlobReader>(new BlobReader(hash, info->size, std::move(file)));
}

Result<std::string> BlobStore::Get(const std::string& hash) {
  PM_ASSIGN_OR_RETURN(std::unique_ptr<BlobReader> r, NewReader(hash));
  std::string out;
  out.reserve(r->size());
  char buf[kReadChunk];
  while (true) {
    PM_ASSIGN_OR_RETURN(size_t n, r->Read(buf, sizeof buf));
    if (n == 0) break;
    out.append(buf, n);
  }
  return out;
}

Status BlobStore::Verify(const std::string& hash) {
  PM_ASSIGN_OR_RETURN(std::unique_ptr<BlobReader> r, NewReader(hash));
  char buf[kReadChunk];
  while (true) {
    PM_ASSIGN_OR_RETURN(size_t n, r->Read(buf, sizeof buf));
    if (n == 0) return Status::Ok();
  }
}

Result<bool> BlobStore::Exists(const std::string& hash) {
  PM_RETURN_IF_ERROR(CheckHash(hash));
  Result<FileInfo> info = fs_->Stat(PathFor(hash));
  if (info.ok()) return true;
  if (info.status().code() == StatusCode::kNotFound) return false;
  return info.status();
}

Result<GcReport> BlobStore::CollectGarbage(const std::unordered_set<std::string>& referenced,
                                           int64_t now_us, int64_t grace_us) {
  if (grace_us < 0) return InvalidArgument("GC grace period is negative");
  std::unique_lock<std::shared_mutex> guard(gc_mutex_);
  PM_ASSIGN_OR_RETURN(std::unique_ptr<FileLock> file_guard, LockAcrossProcesses(false));
  const int64_t cutoff = now_us - grace_us;  // files with mtime <= cutoff are old enough
  GcReport report;

  PM_ASSIGN_OR_RETURN(std::vector<std::string> top, fs_->ListDir(root_));
  for (const std::string& fan : top) {
    if (!IsHexName(fan, 2)) continue;  // tmp/ and anything foreign
    const std::string dir = root_ + "/" + fan;
    PM_ASSIGN_OR_RETURN(std::vector<std::string> names, fs_->ListDir(dir));
    bool removed_any = false;
    for (const std::string& rest : names) {
      if (!IsHexName(rest, 62)) continue;
      const std::string hash = fan + rest;
      if (referenced.count(hash) != 0) {
        ++report.kept_referenced;
        continue;
      }
      const std::string path = dir + "/" + rest;
      PM_ASSIGN_OR_RETURN(FileInfo info, fs_->Stat(path));
      if (info.mtime_us > cutoff) {
        ++report.kept_young;
        continue;
      }
      PM_RETURN_IF_ERROR(fs_->DeleteFile(path));
      removed_any = true;
      report.removed.push_back(hash);
      report.removed_bytes += info.size;
    }
    if (removed_any) PM_RETURN_IF_ERROR(fs_->SyncDir(dir));
  }

  const std::string tmp = root_ + "/" + kTempDir;
  PM_ASSIGN_OR_RETURN(std::vector<std::string> temps, fs_->ListDir(tmp));
  for (const std::string& name : temps) {
    const std::string path = tmp + "/" + name;
    Result<FileInfo> info = fs_->Stat(path);
    if (!info.ok() || info->is_directory || info->mtime_us > cutoff) continue;
    if (fs_->DeleteFile(path).ok()) ++report.removed_temp_files;
  }
  return report;
}

}  // namespace pointmark::storage
