// A thin RAII wrapper over sqlite3: Database, Statement, Transaction.
//
// Errors come back as Status carrying SQLite's message ("SQLITE_CONSTRAINT:
// UNIQUE constraint failed: tokens.hash"); nothing throws. Constraint
// violations map to kAlreadyExists (UNIQUE/PRIMARY KEY) or
// kFailedPrecondition (FOREIGN KEY/CHECK/NOT NULL), SQLITE_BUSY to
// kUnavailable, SQLITE_CORRUPT/NOTADB to kDataLoss, the rest to kInternal.
//
// Thread safety: a Database is one sqlite3 connection, opened with
// SQLITE_OPEN_FULLMUTEX, but a connection has one transaction state, so callers
// must not interleave transactions from several threads on one Database.
// The Escrow facade does this by serialising all access behind a mutex.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "base/status.h"

struct sqlite3;
struct sqlite3_stmt;

namespace pointmark::storage {

struct DatabaseOptions {
  // How long a statement waits on another connection's lock before failing with
  // kUnavailable (PRAGMA busy_timeout). Default 5000 ms.
  int busy_timeout_ms = 5000;
  // Create the file if missing. Default true.
  bool create_if_missing = true;
  // The registered sqlite3_vfs to open the file through; empty (the default)
  // is SQLite's default VFS. Tests name a fault-injecting one
  // (storage/testing/fault_injecting_vfs.h); an unknown name fails the open.
  std::string vfs = {};
};

class Statement;

// One connection. Open() applies, and checks, the pragmas every connection
// needs: journal_mode=WAL, synchronous=FULL, foreign_keys=ON, busy_timeout.
class Database {
 public:
  static Result<Database> Open(const std::string& path, const DatabaseOptions& options = {});

  Database(Database&& other) noexcept;
  Database& operator=(Database&& other) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  ~Database();  // sqlite3_close_v2

  // Runs one or more ;-separated statements that return no rows of interest.
  Status Exec(std::string_view sql);
  // Compiles one statement; the Statement must not outlive this Database.
  Result<Statement> Prepare(std::string_view sql);

  // Convenience for single-value queries (PRAGMAs, counts): the first column of
  // the first row; kNotFound if there is no row. The statement runs to its end,
  // so an error committing what it changed (a PRAGMA that writes) is returned.
  Result<int64_t> QueryInt64(std::string_view sql);
  Result<std::string> QueryText(std::string_view sql);

  int64_t last_insert_rowid() const;
  int64_t total_changes() const;  // rows changed by INSERT/UPDATE/DELETE since open
  bool in_transaction() const;    // false in autocommit mode
  const std::string& path() const { return path_; }
  sqlite3* raw() const { return db_; }

 private:
  Database(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  sqlite3* db_ = nullptr;
  std::string path_;
};

// A prepared statement. Binding methods chain and remember the first error,
// which Step()/Run() then return, so call sites stay short:
//   PM_ASSIGN_OR_RETURN(auto st, db.Prepare("SELECT ... WHERE id = ?1"));
//   st.Bind(1, id);
//   PM_ASSIGN_OR_RETURN(bool row, st.Step());
// Parameter indexes and column indexes follow SQLite (parameters from 1,
// columns from 0). Not thread-safe.
class Statement {
 public:
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();  // sqlite3_finalize

  Statement& Bind(int index, int64_t value);
  Statement& Bind(int index, int value) { return Bind(index, static_cast<int64_t>(value)); }
  Statement& Bind(int index, double value);
  Statement& Bind(int index, std::string_view text);  // TEXT, copied
  Statement& Bind(int index, const char* text) { return Bind(index, std::string_view(text)); }
  Statement& Bind(int index, const std::string& text) {
    return Bind(index, std::string_view(text));
  }
  Statement& BindBlob(int index, std::string_view bytes);  // BLOB, copied
  Statement& BindNull(int index);
  // TEXT or NULL.
  Statement& Bind(int index, const std::optional<std::string>& text);

  // Advances: true if a row is available, false when done.
  Result<bool> Step();
  // Steps to completion, ignoring rows (for INSERT/UPDATE/DELETE).
  Status Run();
  // Makes the statement runnable again; bindings are cleared.
  void Reset();

  bool IsNull(int column) const;
  int64_t ColumnInt64(int column) const;
  double ColumnDouble(int column) const;
  std::string ColumnText(int column) const;
  std::string ColumnBlob(int column) const;
  std::optional<std::string> ColumnOptionalText(int column) const;
  std::optional<int64_t> ColumnOptionalInt64(int column) const;

 private:
  friend class Database;
  Statement(sqlite3_stmt* stmt, sqlite3* db) : stmt_(stmt), db_(db) {}
  Statement& Check(int rc, int index);
  sqlite3_stmt* stmt_ = nullptr;
  sqlite3* db_ = nullptr;
  Status bind_error_;
};

// An open transaction; rolled back on destruction unless Commit() succeeded.
class Transaction {
 public:
  enum class Mode {
    kDeferred,   // BEGIN DEFERRED: for reads
    kImmediate,  // BEGIN IMMEDIATE: takes the write lock up front; for writes
  };
  static Result<Transaction> Begin(Database& db, Mode mode);

  Transaction(Transaction&& other) noexcept;
  Transaction& operator=(Transaction&&) = delete;
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();

  // A failed COMMIT is rolled back. When the failure was the fsync of the
  // write-ahead log, the message starts with kCommitOutcomeUnknown: the
  // transaction is not visible, but its commit frame may be in the WAL, and
  // recovery after a crash would replay it.
  Status Commit();
  // Explicit rollback; the destructor does the same, ignoring errors.
  Status Rollback();

 private:
  explicit Transaction(Database* db) : db_(db) {}
  Database* db_;  // null once committed or rolled back
};

// The Status for SQLite result code `rc` on `db` (with sqlite3_errmsg).
Status SqliteError(sqlite3* db, int rc, std::string_view context);

// How the message of a commit that may or may not have happened begins
// (Transaction::Commit).
extern const char kCommitOutcomeUnknown[];

}  // namespace pointmark::storage
