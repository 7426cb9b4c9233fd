// The server's escrow: one data directory holding the SQLite database
// (escrow.db, WAL) and the blob files (blobs/), opened under a master key.
//
//   PM_ASSIGN_OR_RETURN(auto escrow, Escrow::Open({.data_dir = dir}, master_key));
//   PM_RETURN_IF_ERROR(escrow->WithTransaction([&](Tx& tx) -> Status {
//     PM_ASSIGN_OR_RETURN(auto info, tx.keys().Rotate("default"));
//     return tx.audit().Append({caller, "RotateKey", "default", "OK"}).status();
//   }));
//
// Thread safety: Escrow is thread-safe. Transactions are serialised on one
// connection behind a mutex (the server's 2-8 workers do their heavy work, core
// and blob I/O, outside transactions; transactions only touch rows). Tx and
// the stores it hands out are valid only inside the callback, on its thread.
// Calling WithTransaction from inside a callback is kFailedPrecondition.
// Authenticate and AuditHeadNow use a second, read-only connection, and
// VerifyAuditLog one of its own (WAL snapshots): no call's authentication
// waits behind another's fsync'd commit or behind the audit chain's walk.
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "base/status.h"
#include "storage/asset_store.h"
#include "storage/audit_log.h"
#include "storage/blob_store.h"
#include "storage/claim_store.h"
#include "storage/clock.h"
#include "storage/database.h"
#include "storage/evidence_keys.h"
#include "storage/file_lock.h"
#include "storage/file_system.h"
#include "storage/key_vault.h"
#include "storage/master_key.h"
#include "storage/token_store.h"

namespace pointmark::storage {

struct EscrowOptions {
  // Directory for escrow.db and blobs/; created (0700) if missing. Required.
  std::string data_dir;
  // Empty (the default): the rows live in DATA_DIR/escrow.db (SQLite), and
  // the data dir is locked to this process. A PostgreSQL URL
  // (postgresql://...): the rows live there, DATA_DIR holds the blobs only
  // and is shared by every server on that database (docs/storage.md).
  std::string database = {};
  // Not owned; must outlive the Escrow. Default: FileSystem::Default().
  // Used for the blob store and directories (SQLite does its own I/O).
  FileSystem* fs = nullptr;
  // Default: SystemNowMicros.
  Clock clock;
  // SQLite busy timeout, for other processes holding the lock. Default 5000 ms.
  int busy_timeout_ms = 5000;
  // Age below which unreferenced blobs survive GC. Default 1 day.
  int64_t gc_grace_us = int64_t{24} * 3600 * 1000000;
  // The SQLite VFS every connection of the escrow opens escrow.db through
  // (DatabaseOptions::vfs); empty (the default) is SQLite's own. Set by
  // fault-injection tests only.
  std::string sqlite_vfs = {};
};

class Escrow;

// The handle a transaction callback receives.
class Tx {
 public:
  KeyVault& keys() { return *keys_; }
  TokenStore& tokens() { return *tokens_; }
  AssetStore& assets() { return *assets_; }
  ClaimStore& claims() { return *claims_; }
  EvidenceKeys& evidence_keys() { return *evidence_keys_; }
  AuditLog& audit() { return *audit_; }
  // Raw connection, for queries the stores do not offer (and tests).
  Database& db() { return *db_; }
  bool read_only() const { return read_only_; }

 private:
  friend class Escrow;
  Tx() = default;
  Database* db_ = nullptr;
  KeyVault* keys_ = nullptr;
  TokenStore* tokens_ = nullptr;
  AssetStore* assets_ = nullptr;
  ClaimStore* claims_ = nullptr;
  EvidenceKeys* evidence_keys_ = nullptr;
  AuditLog* audit_ = nullptr;
  bool read_only_ = false;
};

class Escrow {
 public:
  // Creates the directories and database as needed, applies migrations, and
  // checks the master key against the one the escrow was created with
  // (kFailedPrecondition on mismatch, so a wrong key never produces garbage).
  // SQLite: holds DATA_DIR/LOCK until destroyed, so a second Open of the same
  // data dir, from any process, is kFailedPrecondition. PostgreSQL: no such
  // lock; write transactions are serialised by the database instead.
  static Result<std::unique_ptr<Escrow>> Open(const EscrowOptions& options,
                                              const MasterKey& master_key);
  ~Escrow();  // cleanses the audit key it keeps for VerifyAuditLog

  // Runs `fn` in one BEGIN IMMEDIATE transaction and commits if it returns OK.
  // Rolls back, returning the error, if `fn` fails or throws (kInternal), if an
  // audit Append failed inside it, or if it changed rows without appending an
  // audit entry (kFailedPrecondition). Append in the same callback as the change.
  // To audit a failed attempt, append in a second transaction after this one.
  Status WithTransaction(const std::function<Status(Tx&)>& fn);
  // Runs `fn` in a BEGIN DEFERRED transaction with PRAGMA query_only on:
  // writes fail. For reads that reveal nothing needing audit (authentication,
  // idempotency checks).
  Status WithReadTransaction(const std::function<Status(Tx&)>& fn);

  // TokenStore::Authenticate on the read connection (see Thread safety).
  Result<Principal> Authenticate(std::string_view token, std::string* revoked_id = nullptr);
  // Convenience: one audit entry in its own transaction.
  Status AppendAudit(const AuditRecord& record);
  // Verifies the audit chain (read transaction), and that it holds `anchor`
  // when one is given (AuditLog::Verify).
  Result<AuditVerification> VerifyAuditLog(const std::optional<AuditHead>& anchor = std::nullopt);
  // Makes evidence key version 1 when the escrow has none (a new escrow, or
  // one from before schema v4), audited under `caller`; returns whether it
  // made one. The server calls it at init and at every start.
  Result<bool> EnsureEvidenceKey(std::string_view caller);
  // The audit head without walking the chain (AuditLog::Head, read transaction).
  Result<AuditHead> AuditHeadNow();
  // Removes blobs no asset or cache row references that are older than
  // gc_grace_us. The live set is read in a read transaction, then the files are
  // scanned without holding the transaction mutex.
  Result<GcReport> CollectGarbage();

  // Thread-safe; independent of transactions.
  BlobStore& blobs() { return *blobs_; }
  // The SQLite file, or the PostgreSQL URL without its password.
  const std::string& database_path() const;
  Backend backend() const { return db_->backend(); }
  const std::string& data_dir() const { return options_.data_dir; }

 private:
  Escrow() = default;
  Status Run(bool read_only, const std::function<Status(Tx&)>& fn);
  // `fn` in a snapshot of the read connection, behind read_mu_ only.
  Status RunOnReadConnection(const std::function<Status()>& fn);
  // A new connection to the escrow's database (SQLite file or PostgreSQL).
  Result<Database> Connect(bool create_if_missing) const;

  EscrowOptions options_;
  std::unique_ptr<FileLock> lock_;  // SQLite only; first acquired, last released
  std::unique_ptr<Database> db_;
  std::unique_ptr<BlobStore> blobs_;
  std::unique_ptr<KeyVault> keys_;
  std::unique_ptr<TokenStore> tokens_;
  std::unique_ptr<AssetStore> assets_;
  std::unique_ptr<ClaimStore> claims_;
  std::unique_ptr<EvidenceKeys> evidence_keys_;
  std::unique_ptr<AuditLog> audit_;
  std::mutex mu_;  // serialises transactions on db_
  // The read connection and the stores that read through it.
  std::unique_ptr<Database> read_db_;
  std::unique_ptr<TokenStore> read_tokens_;
  std::unique_ptr<AuditLog> read_audit_;
  std::string audit_key_for_verify_;  // for VerifyAuditLog's own connection; cleansed
  std::mutex read_mu_;                // serialises use of read_db_
};

}  // namespace pointmark::storage
