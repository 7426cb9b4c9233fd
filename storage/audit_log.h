// A tamper-evident, append-only audit log (a hash chain with a keyed head).
//
//   entry_hash(n) = SHA-256(entry_hash(n-1) || canonical(n, time, caller, rpc, object, result))
//   mac(n)        = HMAC-SHA-256(audit_key, entry_hash(n))
//   head          = (last seq, last entry_hash, HMAC(audit_key, "head" || seq || hash))
// with entry_hash(0) = 32 zero bytes and audit_key = HKDF(master key). The
// canonical encoding is specified in docs/storage.md. The head, kept in the
// meta table and updated in the same transaction as each append, makes
// deleting the newest entries detectable; the MACs make rewriting the chain
// without the master key detectable. Not detected: restoring an entire older
// copy of the database (a rollback); anchor the head externally for that.
//
// Append writes in the caller's transaction, so the entry commits or rolls back
// together with the change it records; Escrow refuses to commit a transaction
// that changed rows without appending, or whose Append failed (fail closed).
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/pagination.h"
#include "storage/sqlite.h"

namespace pointmark::storage {

struct AuditRecord {
  std::string caller;  // token id, or a fixed name such as "system" / "init"
  std::string rpc;     // e.g. "Embed", "Verify", "RotateKey"
  std::string object;  // what was touched: asset / claim / token id, "key:v" ...
  std::string result;  // e.g. "OK" or a status code name
};

struct AuditEntry : AuditRecord {
  int64_t seq = 0;  // 1, 2, 3, ... without gaps
  int64_t time_us = 0;
  std::string prev_hash;   // raw 32 bytes
  std::string entry_hash;  // raw 32 bytes
  std::string mac;         // raw 32 bytes
};

struct AuditVerification {
  bool ok = false;
  int64_t entries_checked = 0;
  int64_t first_bad_seq = 0;  // 0 when ok; the seq at which the chain first fails
  std::string reason;         // empty when ok, e.g. "entry_hash mismatch"
};

struct ListAuditOptions {
  int page_size = 0;       // see EffectivePageSize
  std::string page_token;  // "" for the first page
};

class AuditLog {
 public:
  // Constructed by Escrow; `audit_key` is 32 bytes; pointers must outlive this.
  AuditLog(Database* db, const Clock* clock, std::string audit_key);

  // Appends one entry within the current write transaction. Fields are free
  // text (NUL bytes allowed) up to 4096 bytes each.
  Result<AuditEntry> Append(const AuditRecord& record);
  // Oldest first.
  Result<Page<AuditEntry>> List(const ListAuditOptions& options);
  // Checks the whole chain and the head. Errors only for I/O failures; a
  // broken chain is reported in the result.
  Result<AuditVerification> Verify();

  // Appends made through this object since construction (Escrow's fail-closed check).
  int64_t append_count() const { return append_count_; }
  // Whether an Append has failed since the last ResetFailure (Escrow's check).
  bool append_failed() const { return append_failed_; }
  void ResetFailure() { append_failed_ = false; }

 private:
  Result<AuditEntry> AppendImpl(const AuditRecord& record);
  Database* db_;
  const Clock* clock_;
  std::string audit_key_;
  int64_t append_count_ = 0;
  bool append_failed_ = false;
};

}  // namespace pointmark::storage
