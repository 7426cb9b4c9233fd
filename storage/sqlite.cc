// The SQLite backend of storage/database.h: the embedded default.
#include <sqlite3.h>

#include <utility>

#include "storage/database.h"
#include "storage/database_driver.h"

namespace pointmark::storage {
namespace {

// The Status for SQLite result code `rc` on `db` (with sqlite3_errmsg).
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

class SqliteStatement final : public internal::StatementImpl {
 public:
  SqliteStatement(sqlite3_stmt* stmt, sqlite3* db) : stmt_(stmt), db_(db) {}
  ~SqliteStatement() override { sqlite3_finalize(stmt_); }

  void BindInt64(int index, int64_t value) override {
    Check(sqlite3_bind_int64(stmt_, index, value), index);
  }
  void BindDouble(int index, double value) override {
    Check(sqlite3_bind_double(stmt_, index, value), index);
  }
  void BindText(int index, std::string_view text) override {
    // A null data pointer would bind NULL; an empty view must bind ''.
    Check(sqlite3_bind_text64(stmt_, index, text.data() != nullptr ? text.data() : "", text.size(),
                              SQLITE_TRANSIENT, SQLITE_UTF8),
          index);
  }
  void BindBlob(int index, std::string_view bytes) override {
    // A zero-length blob must still be a BLOB, not NULL: pass a non-null pointer.
    static const char kEmpty = 0;
    Check(sqlite3_bind_blob64(stmt_, index, bytes.empty() ? &kEmpty : bytes.data(), bytes.size(),
                              SQLITE_TRANSIENT),
          index);
  }
  void BindNull(int index) override { Check(sqlite3_bind_null(stmt_, index), index); }

  Result<bool> Step() override {
    if (!bind_error_.ok()) return bind_error_;
    int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    // Reset so the statement's locks are released; keep the step's error.
    Status s = SqliteError(db_, rc, "step");
    sqlite3_reset(stmt_);
    return s;
  }
  void Reset() override {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    bind_error_ = Status::Ok();
  }

  int ColumnCount() const override { return sqlite3_column_count(stmt_); }
  bool IsNull(int column) const override {
    return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
  }
  int64_t ColumnInt64(int column) const override { return sqlite3_column_int64(stmt_, column); }
  double ColumnDouble(int column) const override { return sqlite3_column_double(stmt_, column); }
  std::string ColumnText(int column) const override {
    const unsigned char* p = sqlite3_column_text(stmt_, column);
    int n = sqlite3_column_bytes(stmt_, column);
    return p == nullptr ? std::string() : std::string(reinterpret_cast<const char*>(p), n);
  }
  std::string ColumnBlob(int column) const override {
    const void* p = sqlite3_column_blob(stmt_, column);
    int n = sqlite3_column_bytes(stmt_, column);
    return p == nullptr ? std::string() : std::string(static_cast<const char*>(p), n);
  }

 private:
  void Check(int rc, int index) {
    if (rc != SQLITE_OK && bind_error_.ok()) {
      bind_error_ = SqliteError(db_, rc, "bind parameter " + std::to_string(index));
    }
  }
  sqlite3_stmt* stmt_;
  sqlite3* db_;
  Status bind_error_;
};

class SqliteConnection final : public internal::Connection {
 public:
  SqliteConnection(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  ~SqliteConnection() override { sqlite3_close_v2(db_); }

  Backend backend() const override { return Backend::kSqlite; }
  const std::string& name() const override { return path_; }

  Status Exec(std::string_view sql) override {
    std::string text(sql);
    char* err = nullptr;
    int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, &err);
    sqlite3_free(err);  // the same text is in sqlite3_errmsg
    if (rc != SQLITE_OK) return SqliteError(db_, rc, "exec");
    return Status::Ok();
  }

  Result<std::unique_ptr<internal::StatementImpl>> Prepare(std::string_view sql) override {
    sqlite3_stmt* stmt = nullptr;
    int rc = sqlite3_prepare_v2(db_, sql.data(), static_cast<int>(sql.size()), &stmt, nullptr);
    if (rc != SQLITE_OK) {
      return SqliteError(db_, rc, "prepare '" + std::string(sql.substr(0, 60)) + "'");
    }
    if (stmt == nullptr) return InvalidArgument("prepare: empty SQL");
    return std::unique_ptr<internal::StatementImpl>(new SqliteStatement(stmt, db_));
  }

  Status Begin(Transaction::Mode mode) override {
    return Exec(mode == Transaction::Mode::kImmediate ? "BEGIN IMMEDIATE" : "BEGIN DEFERRED");
  }

  Status Commit() override {
    Status s = Exec("COMMIT");
    if (s.ok()) return s;
    // The fsync that makes a WAL commit durable runs after its commit frame is
    // written. When it fails, SQLite leaves the WAL index as it was, so no live
    // connection sees the transaction; but the frame is in the WAL file, and
    // recovery after a crash replays it. Say "unknown", not "failed".
    const bool outcome_unknown = sqlite3_extended_errcode(db_) == SQLITE_IOERR_FSYNC;
    // A failed COMMIT (e.g. SQLITE_BUSY or I/O) may leave the transaction open.
    if (in_transaction()) (void)Exec("ROLLBACK");
    return s.WithContext(outcome_unknown ? kCommitOutcomeUnknown : "commit");
  }
  Status Rollback() override { return Exec("ROLLBACK"); }
  bool in_transaction() const override { return sqlite3_get_autocommit(db_) == 0; }
  int64_t total_changes() const override { return sqlite3_total_changes64(db_); }

  Result<int64_t> SchemaVersion() override {
    PM_ASSIGN_OR_RETURN(std::unique_ptr<internal::StatementImpl> st,
                        Prepare("PRAGMA user_version"));
    PM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) return Internal("PRAGMA user_version returned no row");
    return st->ColumnInt64(0);
  }
  Status SetSchemaVersion(int64_t version) override {
    return Exec("PRAGMA user_version = " + std::to_string(version));
  }
  Status SetQueryOnly(bool on) override {
    return Exec(on ? "PRAGMA query_only = 1" : "PRAGMA query_only = 0");
  }

  // Single-value PRAGMA reads at open; runs the statement to its end (PRAGMA
  // journal_mode = WAL on a new file writes the header then).
  Result<std::string> Pragma(std::string_view sql) {
    PM_ASSIGN_OR_RETURN(std::unique_ptr<internal::StatementImpl> st, Prepare(sql));
    PM_ASSIGN_OR_RETURN(bool row, st->Step());
    if (!row) return Internal(std::string(sql) + " returned no row");
    std::string value = st->ColumnText(0);
    while (true) {
      PM_ASSIGN_OR_RETURN(bool more, st->Step());
      if (!more) break;
    }
    return value;
  }

 private:
  sqlite3* db_;
  std::string path_;
};

}  // namespace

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
  auto connection = std::make_unique<SqliteConnection>(raw, path);
  SqliteConnection& c = *connection;
  Database db(std::move(connection));
  PM_RETURN_IF_ERROR(c.Exec("PRAGMA busy_timeout = " + std::to_string(options.busy_timeout_ms)));
  PM_ASSIGN_OR_RETURN(std::string mode, c.Pragma("PRAGMA journal_mode = WAL"));
  if (mode != "wal")
    return FailedPrecondition(path + ": journal_mode is '" + mode + "', needs 'wal'");
  PM_RETURN_IF_ERROR(c.Exec("PRAGMA synchronous = FULL; PRAGMA foreign_keys = ON"));
  PM_ASSIGN_OR_RETURN(std::string fk, c.Pragma("PRAGMA foreign_keys"));
  if (fk != "1") return FailedPrecondition("this SQLite build cannot enforce foreign keys");
  return db;
}

}  // namespace pointmark::storage
