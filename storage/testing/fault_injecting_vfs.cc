#include "storage/testing/fault_injecting_vfs.h"

#include <sqlite3.h>

#include <cstring>

namespace pointmark::storage::testing {
namespace {

// Our file object: SQLite allocates vfs->szOsFile bytes, which hold this
// header followed by the wrapped VFS's own file object.
struct FaultFile {
  sqlite3_file base;  // first: SQLite sees a sqlite3_file*
  FaultInjectingVfs* owner;
  FaultInjectingVfs::FileKind kind;

  sqlite3_file* real() { return reinterpret_cast<sqlite3_file*>(this + 1); }
};
static_assert(sizeof(FaultFile) % 8 == 0, "the wrapped file object must stay 8-byte aligned");

FaultFile* AsFault(sqlite3_file* f) { return reinterpret_cast<FaultFile*>(f); }
sqlite3_file* Real(sqlite3_file* f) { return AsFault(f)->real(); }

FaultInjectingVfs::FileKind KindOf(int flags) {
  if (flags & SQLITE_OPEN_MAIN_DB) return FaultInjectingVfs::FileKind::kMainDb;
  if (flags & SQLITE_OPEN_WAL) return FaultInjectingVfs::FileKind::kWal;
  if (flags & SQLITE_OPEN_MAIN_JOURNAL) return FaultInjectingVfs::FileKind::kJournal;
  return FaultInjectingVfs::FileKind::kOther;
}

}  // namespace

// The C entry points. The VFS's pAppData is the FaultInjectingVfs; each file
// remembers its owner. Everything not injected is forwarded unchanged.
struct FaultInjectingVfs::Callbacks {
  static sqlite3_vfs* Base(sqlite3_vfs* vfs) {
    return static_cast<FaultInjectingVfs*>(vfs->pAppData)->base_;
  }

  // ------------------------------------------------------------ io methods
  static int Close(sqlite3_file* f) {
    sqlite3_file* real = Real(f);
    return real->pMethods != nullptr ? real->pMethods->xClose(real) : SQLITE_OK;
  }
  static int Read(sqlite3_file* f, void* buf, int n, sqlite3_int64 offset) {
    return Real(f)->pMethods->xRead(Real(f), buf, n, offset);
  }
  static int Write(sqlite3_file* f, const void* buf, int n, sqlite3_int64 offset) {
    if (int rc = AsFault(f)->owner->Hit(Op::kWrite, AsFault(f)->kind); rc != SQLITE_OK) return rc;
    return Real(f)->pMethods->xWrite(Real(f), buf, n, offset);
  }
  static int Truncate(sqlite3_file* f, sqlite3_int64 size) {
    if (int rc = AsFault(f)->owner->Hit(Op::kTruncate, AsFault(f)->kind); rc != SQLITE_OK) {
      return rc;
    }
    return Real(f)->pMethods->xTruncate(Real(f), size);
  }
  static int Sync(sqlite3_file* f, int flags) {
    FaultInjectingVfs* owner = AsFault(f)->owner;
    if (int rc = owner->Hit(Op::kSync, AsFault(f)->kind); rc != SQLITE_OK) return rc;
    if (!owner->syncs_reach_disk()) return SQLITE_OK;
    return Real(f)->pMethods->xSync(Real(f), flags);
  }
  static int FileSize(sqlite3_file* f, sqlite3_int64* size) {
    return Real(f)->pMethods->xFileSize(Real(f), size);
  }
  static int Lock(sqlite3_file* f, int level) { return Real(f)->pMethods->xLock(Real(f), level); }
  static int Unlock(sqlite3_file* f, int level) {
    return Real(f)->pMethods->xUnlock(Real(f), level);
  }
  static int CheckReservedLock(sqlite3_file* f, int* out) {
    return Real(f)->pMethods->xCheckReservedLock(Real(f), out);
  }
  static int FileControl(sqlite3_file* f, int op, void* arg) {
    return Real(f)->pMethods->xFileControl(Real(f), op, arg);
  }
  static int SectorSize(sqlite3_file* f) { return Real(f)->pMethods->xSectorSize(Real(f)); }
  static int DeviceCharacteristics(sqlite3_file* f) {
    return Real(f)->pMethods->xDeviceCharacteristics(Real(f));
  }
  // The WAL index lives in shared memory (mmap of -shm), not written by xWrite.
  static int ShmMap(sqlite3_file* f, int region, int size, int extend, void volatile** out) {
    if (Real(f)->pMethods->iVersion < 2) return SQLITE_IOERR_SHMMAP;
    return Real(f)->pMethods->xShmMap(Real(f), region, size, extend, out);
  }
  static int ShmLock(sqlite3_file* f, int offset, int n, int flags) {
    if (Real(f)->pMethods->iVersion < 2) return SQLITE_IOERR_SHMLOCK;
    return Real(f)->pMethods->xShmLock(Real(f), offset, n, flags);
  }
  static void ShmBarrier(sqlite3_file* f) {
    if (Real(f)->pMethods->iVersion >= 2) Real(f)->pMethods->xShmBarrier(Real(f));
  }
  static int ShmUnmap(sqlite3_file* f, int delete_flag) {
    if (Real(f)->pMethods->iVersion < 2) return SQLITE_OK;
    return Real(f)->pMethods->xShmUnmap(Real(f), delete_flag);
  }
  static int Fetch(sqlite3_file* f, sqlite3_int64 offset, int n, void** out) {
    if (Real(f)->pMethods->iVersion < 3) {
      *out = nullptr;  // no memory map: SQLite falls back to xRead
      return SQLITE_OK;
    }
    return Real(f)->pMethods->xFetch(Real(f), offset, n, out);
  }
  static int Unfetch(sqlite3_file* f, sqlite3_int64 offset, void* p) {
    if (Real(f)->pMethods->iVersion < 3) return SQLITE_OK;
    return Real(f)->pMethods->xUnfetch(Real(f), offset, p);
  }

  static const sqlite3_io_methods kIoMethods;

  // ------------------------------------------------------------ vfs methods
  static int Open(sqlite3_vfs* vfs, const char* name, sqlite3_file* f, int flags, int* out_flags) {
    FaultFile* ff = AsFault(f);
    ff->owner = static_cast<FaultInjectingVfs*>(vfs->pAppData);
    ff->kind = KindOf(flags);
    sqlite3_file* real = ff->real();
    std::memset(real, 0, Base(vfs)->szOsFile);
    const int rc = Base(vfs)->xOpen(Base(vfs), name, real, flags, out_flags);
    // SQLite calls xClose whenever pMethods is set, even after a failed open.
    ff->base.pMethods = real->pMethods != nullptr ? &kIoMethods : nullptr;
    return rc;
  }
  static int Delete(sqlite3_vfs* vfs, const char* name, int sync_dir) {
    return Base(vfs)->xDelete(Base(vfs), name, sync_dir);
  }
  static int Access(sqlite3_vfs* vfs, const char* name, int flags, int* out) {
    return Base(vfs)->xAccess(Base(vfs), name, flags, out);
  }
  static int FullPathname(sqlite3_vfs* vfs, const char* name, int n, char* out) {
    return Base(vfs)->xFullPathname(Base(vfs), name, n, out);
  }
  static void* DlOpen(sqlite3_vfs* vfs, const char* name) {
    return Base(vfs)->xDlOpen(Base(vfs), name);
  }
  static void DlError(sqlite3_vfs* vfs, int n, char* out) {
    Base(vfs)->xDlError(Base(vfs), n, out);
  }
  static void (*DlSym(sqlite3_vfs* vfs, void* handle, const char* symbol))(void) {
    return Base(vfs)->xDlSym(Base(vfs), handle, symbol);
  }
  static void DlClose(sqlite3_vfs* vfs, void* handle) { Base(vfs)->xDlClose(Base(vfs), handle); }
  static int Randomness(sqlite3_vfs* vfs, int n, char* out) {
    return Base(vfs)->xRandomness(Base(vfs), n, out);
  }
  static int Sleep(sqlite3_vfs* vfs, int us) { return Base(vfs)->xSleep(Base(vfs), us); }
  static int CurrentTime(sqlite3_vfs* vfs, double* out) {
    return Base(vfs)->xCurrentTime(Base(vfs), out);
  }
  static int GetLastError(sqlite3_vfs* vfs, int n, char* out) {
    return Base(vfs)->xGetLastError != nullptr ? Base(vfs)->xGetLastError(Base(vfs), n, out) : 0;
  }
  static int CurrentTimeInt64(sqlite3_vfs* vfs, sqlite3_int64* out) {
    return Base(vfs)->xCurrentTimeInt64(Base(vfs), out);
  }
};

const sqlite3_io_methods FaultInjectingVfs::Callbacks::kIoMethods = {
    3,  // iVersion: shared memory (WAL) and memory-mapped I/O
    &Callbacks::Close,
    &Callbacks::Read,
    &Callbacks::Write,
    &Callbacks::Truncate,
    &Callbacks::Sync,
    &Callbacks::FileSize,
    &Callbacks::Lock,
    &Callbacks::Unlock,
    &Callbacks::CheckReservedLock,
    &Callbacks::FileControl,
    &Callbacks::SectorSize,
    &Callbacks::DeviceCharacteristics,
    &Callbacks::ShmMap,
    &Callbacks::ShmLock,
    &Callbacks::ShmBarrier,
    &Callbacks::ShmUnmap,
    &Callbacks::Fetch,
    &Callbacks::Unfetch,
};

FaultInjectingVfs::FaultInjectingVfs(std::string name) : name_(std::move(name)) {}

Result<std::unique_ptr<FaultInjectingVfs>> FaultInjectingVfs::Register(const std::string& name) {
  if (name.empty()) return InvalidArgument("a VFS needs a name");
  if (sqlite3_initialize() != SQLITE_OK) return Internal("sqlite3_initialize failed");
  if (sqlite3_vfs_find(name.c_str()) != nullptr) {
    return AlreadyExists("a SQLite VFS named '" + name + "' is already registered");
  }
  sqlite3_vfs* base = sqlite3_vfs_find(nullptr);
  if (base == nullptr) return Internal("SQLite has no default VFS");
  if (base->iVersion < 2) return FailedPrecondition("the default VFS is older than version 2");

  std::unique_ptr<FaultInjectingVfs> v(new FaultInjectingVfs(name));
  v->base_ = base;
  v->vfs_ = std::make_unique<sqlite3_vfs>();
  sqlite3_vfs& vfs = *v->vfs_;
  std::memset(&vfs, 0, sizeof vfs);
  vfs.iVersion = 2;  // up to xCurrentTimeInt64; the system-call hooks stay the base's
  vfs.szOsFile = static_cast<int>(sizeof(FaultFile)) + base->szOsFile;
  vfs.mxPathname = base->mxPathname;
  vfs.zName = v->name_.c_str();
  vfs.pAppData = v.get();
  vfs.xOpen = &Callbacks::Open;
  vfs.xDelete = &Callbacks::Delete;
  vfs.xAccess = &Callbacks::Access;
  vfs.xFullPathname = &Callbacks::FullPathname;
  vfs.xDlOpen = &Callbacks::DlOpen;
  vfs.xDlError = &Callbacks::DlError;
  vfs.xDlSym = &Callbacks::DlSym;
  vfs.xDlClose = &Callbacks::DlClose;
  vfs.xRandomness = &Callbacks::Randomness;
  vfs.xSleep = &Callbacks::Sleep;
  vfs.xCurrentTime = &Callbacks::CurrentTime;
  vfs.xGetLastError = &Callbacks::GetLastError;
  vfs.xCurrentTimeInt64 = &Callbacks::CurrentTimeInt64;
  if (int rc = sqlite3_vfs_register(&vfs, /*makeDflt=*/0); rc != SQLITE_OK) {
    return Internal(std::string("sqlite3_vfs_register: ") + sqlite3_errstr(rc));
  }
  return v;
}

FaultInjectingVfs::~FaultInjectingVfs() {
  if (vfs_ != nullptr) sqlite3_vfs_unregister(vfs_.get());
}

void FaultInjectingVfs::FailOn(Op op, int64_t nth, Fault fault, bool sticky) {
  std::lock_guard<std::mutex> lock(mu_);
  armed_ = true;
  armed_op_ = op;
  armed_fault_ = fault;
  armed_sticky_ = sticky;
  countdown_ = nth > 1 ? nth - 1 : 0;
  failing_ = false;
}

void FaultInjectingVfs::Disarm() {
  std::lock_guard<std::mutex> lock(mu_);
  armed_ = false;
  failing_ = false;
}

void FaultInjectingVfs::SetSyncsReachDisk(bool reach) {
  std::lock_guard<std::mutex> lock(mu_);
  syncs_reach_disk_ = reach;
}

bool FaultInjectingVfs::syncs_reach_disk() const {
  std::lock_guard<std::mutex> lock(mu_);
  return syncs_reach_disk_;
}

int64_t FaultInjectingVfs::calls(Op op) const {
  std::lock_guard<std::mutex> lock(mu_);
  int64_t n = 0;
  for (int64_t c : calls_[static_cast<int>(op)]) n += c;
  return n;
}

int64_t FaultInjectingVfs::calls(Op op, FileKind kind) const {
  std::lock_guard<std::mutex> lock(mu_);
  return calls_[static_cast<int>(op)][static_cast<int>(kind)];
}

int64_t FaultInjectingVfs::injected() const {
  std::lock_guard<std::mutex> lock(mu_);
  return injected_;
}

void FaultInjectingVfs::ResetCounts() {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& row : calls_)
    for (int64_t& c : row) c = 0;
  injected_ = 0;
}

int FaultInjectingVfs::Hit(Op op, FileKind kind) {
  std::lock_guard<std::mutex> lock(mu_);
  ++calls_[static_cast<int>(op)][static_cast<int>(kind)];
  if (!armed_ || op != armed_op_) return SQLITE_OK;
  if (!failing_) {
    if (countdown_ > 0) {
      --countdown_;
      return SQLITE_OK;
    }
    failing_ = true;
  } else if (!armed_sticky_) {
    return SQLITE_OK;  // a one-shot fault has fired
  }
  ++injected_;
  // ENOSPC on fsync or ftruncate is an I/O error to the unix VFS as well.
  switch (op) {
    case Op::kWrite:
      return armed_fault_ == Fault::kDiskFull ? SQLITE_FULL : SQLITE_IOERR_WRITE;
    case Op::kSync:
      return SQLITE_IOERR_FSYNC;
    case Op::kTruncate:
      return SQLITE_IOERR_TRUNCATE;
  }
  return SQLITE_IOERR;
}

}  // namespace pointmark::storage::testing
