#include "storage/sqlite.h"

#include <sqlite3.h>

#include <utility>

namespace pointmark::storage {

Status SqliteError(sqlite3* db, int rc, std::string_view context) {
  std::string msg(context);
  msg += ": ";
  msg += sqlite3_errstr(rc);
  if (db != nullptr && sqlite3_errcode(db) == rc) {
    msg += ": ";
    msg += sqlite3_errmsg(db);
  }
  switch (rc & 0xff) {
    case SQLITE_CONSTRAINT: {
      const int ext = db != nullptr ? sqlite3_extended_errcode(db) : rc;
      if (ext == SQLITE_CONSTRAINT_UNIQUE || ext == SQLITE_CONSTRAINT_PRIMARYKEY) {
        return AlreadyExists(std::move(msg));
      }
      return FailedPrecondition(std::move(msg));
    }
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return Unavailable(std::move(msg));
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return DataLoss(std::move(msg));
    case SQLITE_FULL:
      return ResourceExhausted(std::move(msg));
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
    case SQLITE_READONLY:
      return FailedPrecondition(std::move(msg));
    default:
      return Internal(std::move(msg));
  }
}

// ---------------------------------------------------------------- Database

Result<Database> Database::Open(const std::string& path, const DatabaseOptions& options) {
  sqlite3* raw = nullptr;
  int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_FULLMUTEX;
  if (options.create_if_missing) flags |= SQLITE_OPEN_CREATE;
  int rc = sqlite3_open_v2(path.c_str(), &raw, flags,
                           options.vfs.empty() ? nullptr : options.vfs.c_str());
  if (rc != SQLITE_OK) {
    Status s = SqliteError(raw, rc, "open " + path);
    sqlite3_close_v2(raw);
    return s;
  }
  sqlite3_extended_result_codes(raw, 1);
  Database db(raw, path);
  PM_RETURN_IF_ERROR(db.Exec("PRAGMA busy_timeout = " + std::to_string(options.busy_timeout_ms)));
  PM_ASSIGN_OR_RETURN(std::string mode, db.QueryText("PRAGMA journal_mode = WAL"));
  if (mode != "wal")
    return FailedPrecondition(path + ": journal_mode is '" + mode + "', needs 'wal'");
  PM_RETURN_IF_ERROR(db.Exec("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON"));
  PM_ASSIGN_OR_RETURN(int64_t fk, db.QueryInt64("PRAGMA foreign_keys"));
  if (fk != 1) return FailedPrecondition("this SQLite build cannot enforce foreign keys");
  return db;
}

Database::Database(Database&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

Database& Database::operator=(Database&& other) noexcept {
  if (this != &other) {
    if (db_ != nullptr) sqlite3_close_v2(db_);
    db_ = std::exchange(other.db_, nullptr);
    path_ = std::move(other.path_);
  }
  return *this;
}

Database::~Database() {
  if (db_ != nullptr) sqlite3_close_v2(db_);
}

Status Database::Exec(std::string_view sql) {
  std::string text(sql);
  char* err = nullptr;
  int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &err);
  sqlite3_free(err);  // the same text is in sqlite3_errmsg
  if (rc != SQLITE_OK) return SqliteError(db_, rc, "exec");
  return Status::Ok();
}

Result<Statement> Database::Prepare(std::string_view sql) {
  sqlite3_stmt* stmt = nullptr;
  int rc = sqlite3_prepare_v2(db_, sql.data(), static_cast<int>(sql.size()), &stmt, nullptr);
  if (rc != SQLITE_OK) {
    return SqliteError(db_, rc, "prepare '" + std::string(sql.substr(0, 60)) + "'");
  }
  if (stmt == nullptr) return InvalidArgument("prepare: empty SQL");
  return Statement(stmt, db_);
}

// Both run the statement to its end after reading the value: a statement in
// autocommit mode commits only when it finishes, and PRAGMA journal_mode = WAL
// on a new file writes the header then. Finalizing it unfinished would drop a
// failed commit's error and report a mode that was never written.
Result<int64_t> Database::QueryInt64(std::string_view sql) {
  PM_ASSIGN_OR_RETURN(Statement st, Prepare(sql));
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("query returned no row");
  const int64_t value = st.ColumnInt64(0);
  PM_RETURN_IF_ERROR(st.Run());
  return value;
}

Result<std::string> Database::QueryText(std::string_view sql) {
  PM_ASSIGN_OR_RETURN(Statement st, Prepare(sql));
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("query returned no row");
  std::string value = st.ColumnText(0);
  PM_RETURN_IF_ERROR(st.Run());
  return value;
}

int64_t Database::last_insert_rowid() const { return sqlite3_last_insert_rowid(db_); }
int64_t Database::total_changes() const { return sqlite3_total_changes64(db_); }
bool Database::in_transaction() const { return sqlite3_get_autocommit(db_) == 0; }

// ---------------------------------------------------------------- Statement

Statement::Statement(Statement&& other) noexcept
    : stmt_(std::exchange(other.stmt_, nullptr)),
      db_(other.db_),
      bind_error_(std::move(other.bind_error_)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    if (stmt_ != nullptr) sqlite3_finalize(stmt_);
    stmt_ = std::exchange(other.stmt_, nullptr);
    db_ = other.db_;
    bind_error_ = std::move(other.bind_error_);
  }
  return *this;
}

Statement::~Statement() {
  if (stmt_ != nullptr) sqlite3_finalize(stmt_);
}

Statement& Statement::Check(int rc, int index) {
  if (rc != SQLITE_OK && bind_error_.ok()) {
    bind_error_ = SqliteError(db_, rc, "bind parameter " + std::to_string(index));
  }
  return *this;
}

Statement& Statement::Bind(int index, int64_t value) {
  return Check(sqlite3_bind_int64(stmt_, index, value), index);
}
Statement& Statement::Bind(int index, double value) {
  return Check(sqlite3_bind_double(stmt_, index, value), index);
}
Statement& Statement::Bind(int index, std::string_view text) {
  // A null data pointer would bind NULL; an empty view must bind ''.
  return Check(sqlite3_bind_text64(stmt_, index, text.data() != nullptr ? text.data() : "",
                                   text.size(), SQLITE_TRANSIENT, SQLITE_UTF8),
               index);
}
Statement& Statement::BindBlob(int index, std::string_view bytes) {
  // A zero-length blob must still be a BLOB, not NULL: pass a non-null pointer.
  static const char kEmpty = 0;
  return Check(sqlite3_bind_blob64(stmt_, index, bytes.empty() ? &kEmpty : bytes.data(),
                                   bytes.size(), SQLITE_TRANSIENT),
               index);
}
Statement& Statement::BindNull(int index) { return Check(sqlite3_bind_null(stmt_, index), index); }
Statement& Statement::Bind(int index, const std::optional<std::string>& text) {
  return text.has_value() ? Bind(index, std::string_view(*text)) : BindNull(index);
}

Result<bool> Statement::Step() {
  if (!bind_error_.ok()) return bind_error_;
  int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  // Reset so the statement's locks are released; keep the step's error.
  Status s = SqliteError(db_, rc, "step");
  sqlite3_reset(stmt_);
  return s;
}

Status Statement::Run() {
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, Step());
    if (!row) return Status::Ok();
  }
}

void Statement::Reset() {
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
  bind_error_ = Status::Ok();
}

bool Statement::IsNull(int column) const {
  return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
}
int64_t Statement::ColumnInt64(int column) const { return sqlite3_column_int64(stmt_, column); }
double Statement::ColumnDouble(int column) const { return sqlite3_column_double(stmt_, column); }
std::string Statement::ColumnText(int column) const {
  const unsigned char* p = sqlite3_column_text(stmt_, column);
  int n = sqlite3_column_bytes(stmt_, column);
  return p == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(p), n);
}
std::string Statement::ColumnBlob(int column) const {
  const void* p = sqlite3_column_blob(stmt_, column);
  int n = sqlite3_column_bytes(stmt_, column);
  return p == nullptr ? std::string() : std::string(static_cast<const char*>(p), n);
}
std::optional<std::string> Statement::ColumnOptionalText(int column) const {
  if (IsNull(column)) return std::nullopt;
  return ColumnText(column);
}
std::optional<int64_t> Statement::ColumnOptionalInt64(int column) const {
  if (IsNull(column)) return std::nullopt;
  return ColumnInt64(column);
}

// ---------------------------------------------------------------- Transaction

const char kCommitOutcomeUnknown[] =
    "commit outcome unknown (the write-ahead log could not be synced: the change is not "
    "visible now, but may still appear after a crash and restart; retry idempotently)";

Result<Transaction> Transaction::Begin(Database& db, Mode mode) {
  PM_RETURN_IF_ERROR(db.Exec(mode == Mode::kImmediate ? "BEGIN IMMEDIATE" : "BEGIN DEFERRED"));
  return Transaction(&db);
}

Transaction::Transaction(Transaction&& other) noexcept : db_(std::exchange(other.db_, nullptr)) {}

Transaction::~Transaction() {
  if (db_ != nullptr) (void)Rollback();
}

Status Transaction::Commit() {
  if (db_ == nullptr) return FailedPrecondition("transaction already finished");
  Status s = db_->Exec("COMMIT");
  if (!s.ok()) {
    // The fsync that makes a WAL commit durable runs after its commit frame is
    // written. When it fails, SQLite leaves the WAL index as it was, so no live
    // connection sees the transaction; but the frame is in the WAL file, and
    // recovery after a crash replays it. Say "unknown", not "failed".
    const bool outcome_unknown = sqlite3_extended_errcode(db_->raw()) == SQLITE_IOERR_FSYNC;
    // A failed COMMIT (e.g. SQLITE_BUSY or I/O) may leave the transaction open.
    if (db_->in_transaction()) (void)db_->Exec("ROLLBACK");
    db_ = nullptr;
    return s.WithContext(outcome_unknown ? kCommitOutcomeUnknown : "commit");
  }
  db_ = nullptr;
  return Status::Ok();
}

Status Transaction::Rollback() {
  if (db_ == nullptr) return FailedPrecondition("transaction already finished");
  Database* db = std::exchange(db_, nullptr);
  if (!db->in_transaction()) return Status::Ok();  // SQLite already rolled back (e.g. on I/O error)
  return db->Exec("ROLLBACK");
}

}  // namespace pointmark::storage
