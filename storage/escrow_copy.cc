#include "storage/escrow_copy.h"

#include "storage/database.h"
#include "storage/escrow.h"
#include "storage/schema.h"

namespace pointmark::storage {
namespace {

// One table's columns and how each is bound: i integer, r real, t text, b blob.
struct TableCopy {
  const char* table;
  const char* columns;
  const char* kinds;
  bool identity;  // seq is GENERATED ALWAYS AS IDENTITY in PostgreSQL
};

// Parents before children (foreign keys).
constexpr TableCopy kTables[] = {
    {"meta", "key, value", "tb", false},
    {"key_versions", "id, name, version, state, is_primary, created_at_us, sealed", "ititiib",
     false},
    {"evidence_keys", "version, public_key, sealed, created_at_us", "ibbi", false},
    {"tokens", "seq, id, name, role, token_hash, created_at_us, revoked_at_us", "itttbii", true},
    {"assets",
     "seq, id, external_id, name, recipient, input_format, input_sha256, original_blob, "
     "marked_blob, record_blob, key_name, key_version, params_json, distortion_json, "
     "point_count, created_at_us, copy_nonce, patch_count",
     "ittttttttttittiiti", true},
    {"asset_patch_cache", "asset_id, patch_index, blob_hash, bytes", "titi", false},
    {"asset_cache_use", "asset_id, last_used_us, uses", "tii", false},
    {"asset_derived", "asset_id, kind, blob_hash", "ttt", false},
    {"claims",
     "seq, id, asset_id, created_at_us, caller, suspect_sha256, decision, p_value, c_hat, "
     "report_json, registration_method, payload, signature, evidence_key_version",
     "ittitttrrtttbi", true},
    {"audit_log", "seq, time_us, caller, rpc, object, result, prev_hash, entry_hash, mac",
     "iittttbbb", false},
};

int CountColumns(const char* columns) {
  int n = 1;
  for (const char* c = columns; *c != '\0'; ++c) n += *c == ',';
  return n;
}

void BindColumn(Statement& from, int column, char kind, Statement& to) {
  const int param = column + 1;
  if (from.IsNull(column)) {
    to.BindNull(param);
    return;
  }
  switch (kind) {
    case 'i':
      to.Bind(param, from.ColumnInt64(column));
      break;
    case 'r':
      to.Bind(param, from.ColumnDouble(column));
      break;
    case 'b':
      to.BindBlob(param, from.ColumnBlob(column));
      break;
    default:
      to.Bind(param, from.ColumnText(column));
  }
}

Result<int64_t> CopyTable(Database& source, Database& target, const TableCopy& t) {
  const int n = CountColumns(t.columns);
  if (n != static_cast<int>(std::string_view(t.kinds).size())) {
    return Internal(std::string("table ") + t.table + ": column kinds do not match the columns");
  }
  std::string placeholders;
  for (int i = 1; i <= n; ++i) placeholders += (i > 1 ? ", ?" : "?") + std::to_string(i);
  PM_ASSIGN_OR_RETURN(Statement read,
                      source.Prepare(std::string("SELECT ") + t.columns + " FROM " + t.table));
  PM_ASSIGN_OR_RETURN(Statement write,
                      target.Prepare(std::string("INSERT INTO ") + t.table + " (" + t.columns +
                                     ")" + (t.identity ? " OVERRIDING SYSTEM VALUE" : "") +
                                     " VALUES (" + placeholders + ")"));
  int64_t rows = 0;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, read.Step());
    if (!row) break;
    write.Reset();
    for (int c = 0; c < n; ++c) BindColumn(read, c, t.kinds[c], write);
    PM_RETURN_IF_ERROR(write.Run().WithContext(std::string("copy ") + t.table + " row " +
                                               std::to_string(rows + 1)));
    ++rows;
  }
  if (t.identity) {
    // The next seq continues after the copied ones.
    PM_RETURN_IF_ERROR(target.Exec(std::string("SELECT setval(pg_get_serial_sequence('") + t.table +
                                   "', 'seq'), GREATEST((SELECT MAX(seq) FROM " + t.table +
                                   "), 1), (SELECT COUNT(*) > 0 FROM " + t.table + "))"));
  }
  return rows;
}

}  // namespace

Result<EscrowCopyReport> CopyEscrowToPostgres(const std::string& data_dir,
                                              const std::string& database_url,
                                              const MasterKey& master_key) {
  EscrowOptions source_options;
  source_options.data_dir = data_dir;
  Result<std::unique_ptr<Escrow>> opened = Escrow::Open(source_options, master_key);
  if (!opened.ok()) return opened.status().WithContext("source escrow");
  std::unique_ptr<Escrow> source_escrow = std::move(opened).value();
  PM_ASSIGN_OR_RETURN(AuditVerification source_audit, source_escrow->VerifyAuditLog());
  if (!source_audit.ok) {
    return FailedPrecondition("the source escrow's audit chain does not verify (" +
                              source_audit.reason + " at seq " +
                              std::to_string(source_audit.first_bad_seq) + "); not copied");
  }
  PM_ASSIGN_OR_RETURN(Database source, Database::Open(source_escrow->database_path()));
  PM_ASSIGN_OR_RETURN(Database target, Database::OpenPostgres(database_url));
  PM_RETURN_IF_ERROR(ApplyMigrations(target, EscrowMigrations()).WithContext("target schema"));

  EscrowCopyReport report;
  {
    PM_ASSIGN_OR_RETURN(Transaction read, Transaction::Begin(source, Transaction::Mode::kDeferred));
    PM_ASSIGN_OR_RETURN(Transaction write,
                        Transaction::Begin(target, Transaction::Mode::kImmediate));
    PM_ASSIGN_OR_RETURN(int64_t existing, target.QueryInt64("SELECT COUNT(*) FROM audit_log"));
    if (existing > 0) {
      return FailedPrecondition("the target database already holds an escrow (" +
                                std::to_string(existing) +
                                " audit entries); migrate copies into an empty one only");
    }
    PM_RETURN_IF_ERROR(target.Exec("DELETE FROM meta"));  // what the migrations seeded
    for (const TableCopy& t : kTables) {
      PM_ASSIGN_OR_RETURN(int64_t rows, CopyTable(source, target, t));
      report.rows.emplace_back(t.table, rows);
    }
    for (const auto& [table, rows] : report.rows) {
      PM_ASSIGN_OR_RETURN(int64_t copied, target.QueryInt64("SELECT COUNT(*) FROM " + table));
      PM_ASSIGN_OR_RETURN(int64_t original, source.QueryInt64("SELECT COUNT(*) FROM " + table));
      if (copied != original || copied != rows) {
        return DataLoss("table " + table + ": source has " + std::to_string(original) +
                        " rows, the copy " + std::to_string(copied) + "; rolled back");
      }
    }
    PM_RETURN_IF_ERROR(write.Commit());
  }

  EscrowOptions target_options;
  target_options.data_dir = data_dir;
  target_options.database = database_url;
  Result<std::unique_ptr<Escrow>> reopened = Escrow::Open(target_options, master_key);
  if (!reopened.ok()) return reopened.status().WithContext("copied escrow");
  std::unique_ptr<Escrow> target_escrow = std::move(reopened).value();
  PM_ASSIGN_OR_RETURN(AuditVerification copied_audit, target_escrow->VerifyAuditLog());
  if (!copied_audit.ok || copied_audit.head.seq != source_audit.head.seq ||
      copied_audit.head.hash != source_audit.head.hash) {
    return DataLoss("the copied audit chain does not match the source's (" +
                    (copied_audit.ok ? std::string("another head") : copied_audit.reason) + ")");
  }
  report.audit_head = copied_audit.head;
  report.audit_entries = copied_audit.entries_checked;
  return report;
}

}  // namespace pointmark::storage
