#include "storage/audit_log.h"

#include <openssl/crypto.h>

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr char kPageKind[] = "audit";
constexpr char kHeadKey[] = "audit_head";
constexpr size_t kMaxFieldBytes = 4096;

void Put64(std::string& out, uint64_t v) {
  for (int i = 7; i >= 0; --i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void Put32(std::string& out, uint32_t v) {
  for (int i = 3; i >= 0; --i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
uint64_t Get64(std::string_view in) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | static_cast<unsigned char>(in[i]);
  return v;
}

// docs/storage.md, "Audit entry encoding".
std::string Canonical(int64_t seq, int64_t time_us, const AuditRecord& r) {
  std::string out = "pointmark.audit.v1";
  Put64(out, static_cast<uint64_t>(seq));
  Put64(out, static_cast<uint64_t>(time_us));
  for (const std::string* f : {&r.caller, &r.rpc, &r.object, &r.result}) {
    Put32(out, static_cast<uint32_t>(f->size()));
    out += *f;
  }
  return out;
}

std::string EntryHash(std::string_view prev_hash, int64_t seq, int64_t time_us,
                      const AuditRecord& r) {
  Sha256Hasher h;
  h.Update(prev_hash);
  h.Update(Canonical(seq, time_us, r));
  return h.Finish();
}

std::string HeadMac(std::string_view key, int64_t seq, std::string_view hash) {
  std::string msg = "pointmark.audit.head.v1";
  Put64(msg, static_cast<uint64_t>(seq));
  msg.append(hash);
  return HmacSha256(key, msg);
}

struct HeadRecord {
  int64_t seq = 0;
  std::string hash = std::string(kSha256Size, '\0');
};

// The head record, or nullopt if absent; kDataLoss if malformed or forged.
Result<std::optional<HeadRecord>> ReadHead(Database& db, std::string_view key) {
  PM_ASSIGN_OR_RETURN(Statement st, db.Prepare("SELECT value FROM meta WHERE key = ?1"));
  st.Bind(1, kHeadKey);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<HeadRecord>();
  const std::string v = st.ColumnBlob(0);
  if (v.size() != 8 + 2 * kSha256Size) return DataLoss("audit head record is malformed");
  HeadRecord head;
  head.seq = static_cast<int64_t>(Get64(v));
  head.hash = v.substr(8, kSha256Size);
  if (!ConstantTimeEquals(v.substr(8 + kSha256Size), HeadMac(key, head.seq, head.hash))) {
    return DataLoss("audit head record fails its MAC (tampered, or a different master key)");
  }
  return std::optional<HeadRecord>(head);
}

AuditEntry ReadRow(const Statement& st) {
  AuditEntry e;
  e.seq = st.ColumnInt64(0);
  e.time_us = st.ColumnInt64(1);
  e.caller = st.ColumnText(2);
  e.rpc = st.ColumnText(3);
  e.object = st.ColumnText(4);
  e.result = st.ColumnText(5);
  e.prev_hash = st.ColumnBlob(6);
  e.entry_hash = st.ColumnBlob(7);
  e.mac = st.ColumnBlob(8);
  return e;
}

constexpr char kSelect[] =
    "SELECT seq, time_us, caller, rpc, object, result, prev_hash, entry_hash, mac FROM audit_log ";

}  // namespace

std::string FormatAuditAnchor(const AuditHead& head) {
  return std::to_string(head.seq) + ":" + HexEncode(head.hash);
}

Result<AuditHead> ParseAuditAnchor(std::string_view text) {
  const size_t colon = text.find(':');
  auto bad = [&] {
    return InvalidArgument("audit anchor '" + std::string(text.substr(0, 80)) +
                           "' must be SEQ:HASH, seq >= 1 and 64 hex characters");
  };
  if (colon == std::string_view::npos || colon == 0 || colon > 18) return bad();
  AuditHead head;
  for (char c : text.substr(0, colon)) {
    if (c < '0' || c > '9') return bad();
    head.seq = head.seq * 10 + (c - '0');
  }
  if (head.seq < 1 || text.size() - colon - 1 != 2 * kSha256Size) return bad();
  Result<std::string> hash = HexDecode(text.substr(colon + 1));
  if (!hash.ok()) return bad();
  head.hash = std::move(hash).value();
  return head;
}

AuditLog::AuditLog(Database* db, const Clock* clock, std::string audit_key)
    : db_(db), clock_(clock), audit_key_(std::move(audit_key)) {}

AuditLog::~AuditLog() { OPENSSL_cleanse(audit_key_.data(), audit_key_.size()); }

Result<AuditEntry> AuditLog::Append(const AuditRecord& record) {
  return Counted(AppendImpl(record, /*genesis=*/false));
}

Result<AuditEntry> AuditLog::AppendGenesis(const AuditRecord& record) {
  return Counted(AppendImpl(record, /*genesis=*/true));
}

Result<AuditEntry> AuditLog::Counted(Result<AuditEntry> appended) {
  if (appended.ok()) {
    ++append_count_;
  } else {
    append_failed_ = true;
  }
  return appended;
}

Result<AuditEntry> AuditLog::AppendImpl(const AuditRecord& record, bool genesis) {
  if (!db_->in_transaction()) return FailedPrecondition("audit Append outside a transaction");
  for (const std::string* f : {&record.caller, &record.rpc, &record.object, &record.result}) {
    if (f->size() > kMaxFieldBytes) {
      return InvalidArgument("audit field has " + std::to_string(f->size()) +
                             " bytes, at most 4096 allowed");
    }
  }
  // Chain from the keyed head, not from the last row: if the newest rows were
  // deleted, the next entry then points at a missing predecessor, keeping the
  // deletion visible. A forged head stops all appends (fail closed).
  PM_ASSIGN_OR_RETURN(std::optional<HeadRecord> head, ReadHead(*db_, audit_key_));
  if (genesis) {
    PM_ASSIGN_OR_RETURN(int64_t rows, db_->QueryInt64("SELECT COUNT(*) FROM audit_log"));
    if (head.has_value() || rows > 0)
      return FailedPrecondition("the audit log already has entries; no second genesis");
  } else if (!head.has_value()) {
    return DataLoss(
        "the audit head record is missing: the log was emptied; refusing to start a new chain");
  }
  const HeadRecord prev = head.value_or(HeadRecord{});

  AuditEntry e;
  static_cast<AuditRecord&>(e) = record;
  e.seq = prev.seq + 1;
  e.time_us = (*clock_)();
  e.prev_hash = prev.hash;
  e.entry_hash = EntryHash(e.prev_hash, e.seq, e.time_us, record);
  e.mac = HmacSha256(audit_key_, e.entry_hash);

  PM_ASSIGN_OR_RETURN(Statement ins,
                      db_->Prepare("INSERT INTO audit_log (seq, time_us, caller, rpc, object, "
                                   "result, prev_hash, entry_hash, "
                                   "mac) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"));
  ins.Bind(1, e.seq)
      .Bind(2, e.time_us)
      .Bind(3, e.caller)
      .Bind(4, e.rpc)
      .Bind(5, e.object)
      .Bind(6, e.result)
      .BindBlob(7, e.prev_hash)
      .BindBlob(8, e.entry_hash)
      .BindBlob(9, e.mac);
  PM_RETURN_IF_ERROR(ins.Run().WithContext("audit append"));

  std::string value;
  Put64(value, static_cast<uint64_t>(e.seq));
  value += e.entry_hash;
  value += HeadMac(audit_key_, e.seq, e.entry_hash);
  PM_ASSIGN_OR_RETURN(Statement head_st,
                      db_->Prepare("INSERT INTO meta (key, value) VALUES (?1, ?2) "
                                   "ON CONFLICT (key) DO UPDATE SET value = excluded.value"));
  head_st.Bind(1, kHeadKey).BindBlob(2, value);
  PM_RETURN_IF_ERROR(head_st.Run().WithContext("audit head update"));
  return e;
}

Result<Page<AuditEntry>> AuditLog::List(const ListAuditOptions& options) {
  PM_ASSIGN_OR_RETURN(int page_size, EffectivePageSize(options.page_size));
  PM_ASSIGN_OR_RETURN(int64_t after, DecodePageToken(kPageKind, options.page_token));
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare(std::string(kSelect) + "WHERE seq > ?1 ORDER BY seq LIMIT ?2"));
  st.Bind(1, after).Bind(2, page_size + 1);
  return CollectPage<AuditEntry>(st, page_size, kPageKind, ReadRow);
}

Result<AuditHead> AuditLog::Head() {
  PM_ASSIGN_OR_RETURN(std::optional<HeadRecord> head, ReadHead(*db_, audit_key_));
  if (!head.has_value()) return DataLoss("the audit head record is missing: the log was emptied");
  return AuditHead{head->seq, head->hash};
}

Result<AuditVerification> AuditLog::Verify(const std::optional<AuditHead>& anchor) {
  AuditVerification v;
  auto bad = [&](int64_t seq, std::string reason) {
    v.ok = false;
    v.first_bad_seq = seq;
    v.reason = std::move(reason);
    return v;
  };
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string(kSelect) + "ORDER BY seq"));
  std::string prev(kSha256Size, '\0');
  int64_t expected = 1;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    const AuditEntry e = ReadRow(st);
    if (e.seq != expected) {
      return bad(expected, "entry " + std::to_string(expected) + " is missing (next is " +
                               std::to_string(e.seq) + ")");
    }
    if (!ConstantTimeEquals(e.prev_hash, prev)) {
      return bad(e.seq, "prev_hash does not match the previous entry's hash");
    }
    const std::string hash = EntryHash(prev, e.seq, e.time_us, e);
    if (!ConstantTimeEquals(e.entry_hash, hash)) {
      return bad(e.seq, "entry_hash does not match the entry's fields");
    }
    if (!ConstantTimeEquals(e.mac, HmacSha256(audit_key_, hash))) {
      return bad(e.seq, "mac does not authenticate the entry");
    }
    if (anchor.has_value() && anchor->seq == e.seq && !ConstantTimeEquals(anchor->hash, hash)) {
      return bad(
          e.seq,
          "entry " + std::to_string(e.seq) +
              " differs from the anchor: the log was rolled back to before it, or rewritten");
    }
    prev = hash;
    v.head = {e.seq, hash};
    ++expected;
    ++v.entries_checked;
  }
  const int64_t last = expected - 1;
  Result<std::optional<HeadRecord>> head = ReadHead(*db_, audit_key_);
  if (!head.ok()) {
    if (head.status().code() != StatusCode::kDataLoss) return head.status();
    return bad(last + 1, head.status().message());
  }
  if (!head->has_value()) {
    return bad(last + 1, "audit head record is missing: the log was emptied (" +
                             std::to_string(last) + " entries remain)");
  } else {
    const HeadRecord& h = **head;
    if (h.seq > last) {
      return bad(last + 1, "entries " + std::to_string(last + 1) + ".." + std::to_string(h.seq) +
                               " are missing (the head names " + std::to_string(h.seq) + ")");
    }
    if (h.seq < last) {
      return bad(h.seq + 1, "entries after the head's seq " + std::to_string(h.seq) + " exist");
    }
    if (!ConstantTimeEquals(h.hash, prev)) {
      return bad(last, "the head's hash does not match the last entry");
    }
  }
  if (anchor.has_value() && anchor->seq > last) {
    return bad(last + 1, "the anchor names entry " + std::to_string(anchor->seq) +
                             " but the log ends at " + std::to_string(last) +
                             ": the escrow was rolled back or truncated");
  }
  v.ok = true;
  return v;
}

}  // namespace pointmark::storage
