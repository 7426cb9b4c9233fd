#include "storage/escrow.h"

#include <exception>
#include <unordered_set>

#include <openssl/crypto.h>

#include "storage/crypto.h"
#include "storage/schema.h"

namespace pointmark::storage {
namespace {

constexpr char kDatabaseFile[] = "escrow.db";
constexpr char kBlobDir[] = "blobs";
constexpr char kKdfSalt[] = "pointmark.escrow.v1";

// The escrow whose callback is running on this thread, to refuse nesting.
thread_local const Escrow* tls_running = nullptr;

// PostgreSQL: the lock that lets one server at a time collect garbage ("pmblobgc").
constexpr char kGcLockSql[] = "SELECT pg_try_advisory_lock(8101827224389542755)";

Result<std::string> Derive(const MasterKey& master, std::string_view purpose) {
  return HkdfSha256(master.bytes(), kKdfSalt, purpose, 32);
}

// Stores HMAC(check key, label) on first open and compares it afterwards, so a
// wrong master key is caught before it seals new keys or forks the audit chain.
// The first open also writes the audit log's genesis entry, in the same
// transaction: from then on the log always has a head.
Status CheckMasterKey(Database& db, std::string_view check_key, AuditLog& audit) {
  const std::string expected = HmacSha256(check_key, "pointmark master key check");
  PM_ASSIGN_OR_RETURN(Transaction tx, Transaction::Begin(db, Transaction::Mode::kImmediate));
  PM_ASSIGN_OR_RETURN(Statement st,
                      db.Prepare("SELECT value FROM meta WHERE key = 'master_key_check'"));
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (row) {
    if (!ConstantTimeEquals(st.ColumnBlob(0), expected)) {
      return FailedPrecondition(
          "the master key does not match the one this escrow was created with");
    }
    return tx.Commit();
  }
  PM_ASSIGN_OR_RETURN(Statement ins,
                      db.Prepare("INSERT INTO meta (key, value) VALUES ('master_key_check', ?1)"));
  ins.BindBlob(1, expected);
  PM_RETURN_IF_ERROR(ins.Run());
  PM_RETURN_IF_ERROR(audit
                         .AppendGenesis({"init", "Genesis",
                                         "schema v" + std::to_string(EscrowSchemaVersion()), "OK"})
                         .status());
  return tx.Commit();
}

}  // namespace

Result<std::unique_ptr<Escrow>> Escrow::Open(const EscrowOptions& options,
                                             const MasterKey& master_key) {
  if (options.data_dir.empty()) return InvalidArgument("EscrowOptions.data_dir is empty");
  std::unique_ptr<Escrow> e(new Escrow());
  e->options_ = options;
  if (e->options_.fs == nullptr) e->options_.fs = FileSystem::Default();
  if (!e->options_.clock) e->options_.clock = SystemNowMicros;
  if (e->options_.gc_grace_us < 0) return InvalidArgument("EscrowOptions.gc_grace_us is negative");
  FileSystem& fs = *e->options_.fs;
  const std::string& dir = e->options_.data_dir;
  PM_RETURN_IF_ERROR(fs.CreateDirs(dir));
  if (e->options_.database.empty()) {
    PM_ASSIGN_OR_RETURN(e->lock_, FileLock::Acquire(dir + "/LOCK"));
    // Pre-create the database file with mode 0600; SQLite gives its -wal and
    // -shm files the same permissions.
    const std::string db_path = dir + "/" + kDatabaseFile;
    if (Result<FileInfo> info = fs.Stat(db_path); !info.ok()) {
      if (info.status().code() != StatusCode::kNotFound) return info.status();
      PM_ASSIGN_OR_RETURN(std::unique_ptr<WritableFile> f, fs.NewWritableFile(db_path));
      PM_RETURN_IF_ERROR(f->Close());
    }
  }
  PM_ASSIGN_OR_RETURN(Database db, e->Connect(/*create_if_missing=*/true));
  e->db_ = std::make_unique<Database>(std::move(db));
  PM_RETURN_IF_ERROR(ApplyMigrations(*e->db_, EscrowMigrations()));

  PM_ASSIGN_OR_RETURN(std::string check_key, Derive(master_key, "master-key-check"));
  PM_ASSIGN_OR_RETURN(std::string wrap_key, Derive(master_key, "key-wrap"));
  PM_ASSIGN_OR_RETURN(std::string evidence_wrap_key, Derive(master_key, "evidence-key-wrap"));
  PM_ASSIGN_OR_RETURN(std::string audit_key, Derive(master_key, "audit-mac"));
  Database* d = e->db_.get();
  const Clock* clock = &e->options_.clock;
  e->audit_key_for_verify_ = audit_key;
  e->audit_ = std::make_unique<AuditLog>(d, clock, audit_key);
  PM_ASSIGN_OR_RETURN(Database read_db, e->Connect(/*create_if_missing=*/false));
  e->read_db_ = std::make_unique<Database>(std::move(read_db));
  PM_RETURN_IF_ERROR(e->read_db_->SetQueryOnly(true));
  e->read_tokens_ = std::make_unique<TokenStore>(e->read_db_.get(), clock);
  e->read_audit_ = std::make_unique<AuditLog>(e->read_db_.get(), clock, std::move(audit_key));
  const Status checked = CheckMasterKey(*e->db_, check_key, *e->audit_);
  OPENSSL_cleanse(check_key.data(), check_key.size());
  PM_RETURN_IF_ERROR(checked);

  BlobStoreOptions blob_options;
  blob_options.root = dir + "/" + kBlobDir;
  blob_options.fs = &fs;
  blob_options.shared_between_processes = !e->options_.database.empty();
  PM_ASSIGN_OR_RETURN(e->blobs_, BlobStore::Open(blob_options));

  e->keys_ = std::make_unique<KeyVault>(d, clock, std::move(wrap_key));
  e->tokens_ = std::make_unique<TokenStore>(d, clock);
  e->assets_ = std::make_unique<AssetStore>(d, clock);
  e->claims_ = std::make_unique<ClaimStore>(d, clock);
  e->evidence_keys_ = std::make_unique<EvidenceKeys>(d, clock, std::move(evidence_wrap_key));
  return e;
}

Result<bool> Escrow::EnsureEvidenceKey(std::string_view caller) {
  bool made = false;
  PM_RETURN_IF_ERROR(WithTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<EvidenceKeyInfo> keys, tx.evidence_keys().List());
    if (!keys.empty()) return Status::Ok();
    PM_ASSIGN_OR_RETURN(EvidenceKeyInfo key, tx.evidence_keys().Rotate());
    made = true;
    return tx.audit()
        .Append({std::string(caller), "CreateEvidenceKey",
                 "evidence:" + std::to_string(key.version), "OK"})
        .status();
  }));
  return made;
}

Result<Database> Escrow::Connect(bool create_if_missing) const {
  DatabaseOptions db_options;
  db_options.busy_timeout_ms = options_.busy_timeout_ms;
  db_options.create_if_missing = create_if_missing;
  db_options.vfs = options_.sqlite_vfs;
  if (!options_.database.empty()) return Database::OpenPostgres(options_.database, db_options);
  return Database::Open(options_.data_dir + "/" + kDatabaseFile, db_options);
}

Escrow::~Escrow() { OPENSSL_cleanse(audit_key_for_verify_.data(), audit_key_for_verify_.size()); }

Status Escrow::RunOnReadConnection(const std::function<Status()>& fn) {
  std::lock_guard<std::mutex> lock(read_mu_);
  PM_ASSIGN_OR_RETURN(Transaction txn, Transaction::Begin(*read_db_, Transaction::Mode::kDeferred));
  Status s = fn();
  (void)txn.Rollback();  // read-only: nothing to commit
  return s;
}

const std::string& Escrow::database_path() const { return db_->path(); }

Status Escrow::Run(bool read_only, const std::function<Status(Tx&)>& fn) {
  if (tls_running == this) {
    return FailedPrecondition("transactions on one escrow cannot nest");
  }
  std::lock_guard<std::mutex> lock(mu_);
  PM_ASSIGN_OR_RETURN(Transaction txn,
                      Transaction::Begin(*db_, read_only ? Transaction::Mode::kDeferred
                                                         : Transaction::Mode::kImmediate));
  if (read_only) PM_RETURN_IF_ERROR(db_->SetQueryOnly(true));
  audit_->ResetFailure();
  const int64_t appends_before = audit_->append_count();
  const int64_t changes_before = db_->total_changes();

  Tx tx;
  tx.db_ = db_.get();
  tx.keys_ = keys_.get();
  tx.tokens_ = tokens_.get();
  tx.assets_ = assets_.get();
  tx.claims_ = claims_.get();
  tx.evidence_keys_ = evidence_keys_.get();
  tx.audit_ = audit_.get();
  tx.read_only_ = read_only;

  Status s;
  tls_running = this;
  try {
    s = fn(tx);
  } catch (const std::exception& ex) {
    s = Internal(std::string("transaction callback threw: ") + ex.what());
  } catch (...) {
    s = Internal("transaction callback threw a non-standard exception");
  }
  tls_running = nullptr;

  if (s.ok() && audit_->append_failed()) {
    s = Internal("an audit append failed inside the transaction; rolled back");
  }
  if (s.ok() && !read_only && db_->total_changes() != changes_before &&
      audit_->append_count() == appends_before) {
    s = FailedPrecondition("the transaction changed rows without an audit entry; rolled back");
  }
  if (s.ok()) {
    s = txn.Commit();
  } else {
    (void)txn.Rollback();
  }
  if (read_only) (void)db_->SetQueryOnly(false);
  return s;
}

Status Escrow::WithTransaction(const std::function<Status(Tx&)>& fn) { return Run(false, fn); }

Status Escrow::WithReadTransaction(const std::function<Status(Tx&)>& fn) { return Run(true, fn); }

Result<Principal> Escrow::Authenticate(std::string_view token, std::string* revoked_id) {
  Result<Principal> out = Unauthenticated("invalid or revoked token");
  PM_RETURN_IF_ERROR(RunOnReadConnection([&] {
    out = read_tokens_->Authenticate(token, revoked_id);
    return Status::Ok();
  }));
  return out;
}

Status Escrow::AppendAudit(const AuditRecord& record) {
  return WithTransaction([&](Tx& tx) { return tx.audit().Append(record).status(); });
}

Result<AuditVerification> Escrow::VerifyAuditLog(const std::optional<AuditHead>& anchor) {
  // A connection of its own: the walk is O(entries) and must hold up neither
  // writers nor authentication. One snapshot covers the rows and the head.
  PM_ASSIGN_OR_RETURN(Database db, Connect(/*create_if_missing=*/false));
  PM_RETURN_IF_ERROR(db.SetQueryOnly(true));
  AuditLog audit(&db, &options_.clock, audit_key_for_verify_);
  PM_ASSIGN_OR_RETURN(Transaction txn, Transaction::Begin(db, Transaction::Mode::kDeferred));
  Result<AuditVerification> out = audit.Verify(anchor);
  (void)txn.Rollback();
  return out;
}

Result<AuditHead> Escrow::AuditHeadNow() {
  Result<AuditHead> out = Internal("audit head was not read");
  PM_RETURN_IF_ERROR(RunOnReadConnection([&] {
    out = read_audit_->Head();
    return out.status();
  }));
  return out;
}

Result<GcReport> Escrow::CollectGarbage() {
  // PostgreSQL: one server collects at a time. A session advisory lock on a
  // connection of its own, released when the connection closes.
  std::optional<Database> gc_lock;
  if (backend() == Backend::kPostgres) {
    PM_ASSIGN_OR_RETURN(Database db, Connect(/*create_if_missing=*/false));
    PM_ASSIGN_OR_RETURN(int64_t got, db.QueryInt64(kGcLockSql));
    if (got == 0) return Unavailable("another server is collecting garbage in this escrow");
    gc_lock.emplace(std::move(db));
  }
  std::unordered_set<std::string> referenced;
  PM_RETURN_IF_ERROR(WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<std::string> hashes, tx.assets().ReferencedBlobs());
    referenced.insert(hashes.begin(), hashes.end());
    return Status::Ok();
  }));
  // The file scan runs outside the transaction mutex. A row committed after the
  // snapshot names a blob whose Commit() refreshed its mtime, so the grace
  // period keeps it.
  return blobs_->CollectGarbage(referenced, options_.clock(), options_.gc_grace_us);
}

}  // namespace pointmark::storage
