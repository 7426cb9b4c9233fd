// A tamper-evident, append-only audit log (a hash chain with a keyed head).
//
//   entry_hash(n) = SHA-256(entry_hash(n-1) || canonical(n, time, caller, rpc, object, result))
//   mac(n)        = HMAC-SHA-256(audit_key, entry_hash(n))
//   head          = (last seq, last entry_hash, HMAC(audit_key, "head" || seq || hash))
// with entry_hash(0) = 32 zero bytes and audit_key = HKDF(master key). The
// canonical encoding is specified in docs/storage.md. The head, kept in the
// meta table and updated in the same transaction as each append, makes
// deleting the newest entries detectable; the MACs make rewriting the chain
// without the master key detectable. The escrow's first transaction writes a
// genesis entry, so a log always has a head: a missing head means the log was
// emptied, and Append refuses to start a new chain over it (kDataLoss).
// Restoring an entire older copy of the database (a rollback) is detected only
// against an anchor kept outside: a head (seq, hash) that Verify returns and
// logs, later passed back to Verify, which fails when the log lacks that entry.
//
// Append writes in the caller's transaction, so the entry commits or rolls back
// together with the change it records; Escrow refuses to commit a transaction
// that changed rows without appending, or whose Append failed (fail closed).
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"
#include "storage/pagination.h"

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

// A point in the chain: an entry's seq and entry_hash (raw 32 bytes).
struct AuditHead {
  int64_t seq = 0;
  std::string hash;
};

// "SEQ:HEX", e.g. "12:9f86d0...", the form operators copy and pass back.
std::string FormatAuditAnchor(const AuditHead& head);
// The inverse; kInvalidArgument naming the rule (seq >= 1, 64 hex characters).
Result<AuditHead> ParseAuditAnchor(std::string_view text);

struct AuditVerification {
  bool ok = false;
  int64_t entries_checked = 0;
  int64_t first_bad_seq = 0;  // 0 when ok; the seq at which the chain first fails
  std::string reason;         // empty when ok, e.g. "entry_hash mismatch"
  AuditHead head;             // the last entry checked (seq 0 when none)
};

struct ListAuditOptions {
  int page_size = 0;       // see EffectivePageSize
  std::string page_token;  // "" for the first page
};

class AuditLog {
 public:
  // Constructed by Escrow; `audit_key` is 32 bytes; pointers must outlive this.
  AuditLog(Database* db, const Clock* clock, std::string audit_key);
  ~AuditLog();  // cleanses the MAC key

  // Appends one entry within the current write transaction. Fields are free
  // text (NUL bytes allowed) up to 4096 bytes each. kDataLoss when the head is
  // missing (the log was emptied) or fails its MAC.
  Result<AuditEntry> Append(const AuditRecord& record);
  // Entry 1 of a new log; kFailedPrecondition when the log already has a head
  // or rows. Escrow calls it once, in the transaction that creates the escrow.
  Result<AuditEntry> AppendGenesis(const AuditRecord& record);
  // Oldest first.
  Result<Page<AuditEntry>> List(const ListAuditOptions& options);
  // The head record, MAC-checked, without walking the chain; kDataLoss when
  // it is missing or forged.
  Result<AuditHead> Head();
  // Checks the whole chain and the head, and, given an anchor, that the chain
  // holds that entry (a rollback to before it, or a rewrite, fails). Errors
  // only for I/O failures; a broken chain is reported in the result.
  Result<AuditVerification> Verify(const std::optional<AuditHead>& anchor = std::nullopt);

  // Appends made through this object since construction (Escrow's fail-closed check).
  int64_t append_count() const { return append_count_; }
  // Whether an Append has failed since the last ResetFailure (Escrow's check).
  bool append_failed() const { return append_failed_; }
  void ResetFailure() { append_failed_ = false; }

 private:
  Result<AuditEntry> AppendImpl(const AuditRecord& record, bool genesis);
  // Updates the counters Escrow's fail-closed check reads.
  Result<AuditEntry> Counted(Result<AuditEntry> appended);
  Database* db_;
  const Clock* clock_;
  std::string audit_key_;
  int64_t append_count_ = 0;
  bool append_failed_ = false;
};

}  // namespace pointmark::storage
