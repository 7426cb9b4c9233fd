// The escrow's SQL connection, backend-neutral: Database, Statement, Transaction.
//
// Two backends implement it (storage/database_driver.h): SQLite, the embedded
// default (Database::Open on a file), and PostgreSQL for several servers on one
// database (Database::OpenPostgres on a libpq URL). The stores write one SQL
// text for both: parameters are ?1, ?2, ...; upserts use INSERT ... ON
// CONFLICT; no PRAGMA outside the drivers.
//
// Errors come back as Status carrying the backend's message; nothing throws.
// Unique/primary-key violations map to kAlreadyExists, other constraint
// violations (foreign key, CHECK, NOT NULL) to kFailedPrecondition, lock waits
// that time out and lost connections to kUnavailable, corruption to kDataLoss,
// the rest to kInternal.
//
// Thread safety: a Database is one connection with one transaction state;
// callers must not interleave transactions from several threads on one
// Database. The Escrow facade serialises all access behind a mutex.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark::storage {

struct DatabaseOptions {
  // How long a write transaction waits for another connection's write lock
  // before failing with kUnavailable (SQLite busy_timeout; PostgreSQL
  // lock_timeout on the escrow's advisory lock). Default 5000 ms.
  int busy_timeout_ms = 5000;
  // SQLite: create the file if missing. Default true.
  bool create_if_missing = true;
  // SQLite: the registered sqlite3_vfs to open the file through; empty (the
  // default) is SQLite's default VFS. Tests name a fault-injecting one
  // (storage/testing/fault_injecting_vfs.h); an unknown name fails the open.
  std::string vfs = {};
};

enum class Backend { kSqlite, kPostgres };
const char* BackendName(Backend backend);  // "sqlite", "postgresql"

namespace internal {
class Connection;
class StatementImpl;
}  // namespace internal

class Statement;

// One connection.
class Database {
 public:
  // SQLite on `path`. Applies, and checks, the pragmas every connection needs:
  // journal_mode=WAL, synchronous=FULL, foreign_keys=ON, busy_timeout.
  static Result<Database> Open(const std::string& path, const DatabaseOptions& options = {});
  // PostgreSQL at `url` (postgresql://user@host:port/db?..., or a libpq
  // key=value string). Sets lock_timeout from options.busy_timeout_ms.
  static Result<Database> OpenPostgres(const std::string& url, const DatabaseOptions& options = {});

  explicit Database(std::unique_ptr<internal::Connection> connection);
  Database(Database&& other) noexcept;
  Database& operator=(Database&& other) noexcept;
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;
  ~Database();

  // Runs one or more ;-separated statements that return no rows of interest.
  Status Exec(std::string_view sql);
  // Compiles one statement; the Statement must not outlive this Database.
  Result<Statement> Prepare(std::string_view sql);

  // Convenience for single-value queries (counts): the first column of the
  // first row; kNotFound if there is no row. The statement runs to its end.
  Result<int64_t> QueryInt64(std::string_view sql);
  Result<std::string> QueryText(std::string_view sql);

  // The schema version the escrow's migrations keep (SQLite: PRAGMA
  // user_version; PostgreSQL: the schema_version table, created as 0).
  Result<int64_t> SchemaVersion();
  Status SetSchemaVersion(int64_t version);
  // Makes writes fail until turned off again (SQLite: PRAGMA query_only;
  // PostgreSQL: the current transaction, or the session when none, READ ONLY).
  Status SetQueryOnly(bool on);

  int64_t total_changes() const;  // rows changed by INSERT/UPDATE/DELETE since open
  bool in_transaction() const;    // false in autocommit mode
  Backend backend() const;
  // The SQLite file, or the PostgreSQL URL without its password.
  const std::string& path() const;
  internal::Connection& connection() { return *connection_; }

 private:
  std::unique_ptr<internal::Connection> connection_;
};

// A prepared statement. Binding methods chain and remember the first error,
// which Step()/Run() then return, so call sites stay short:
//   PM_ASSIGN_OR_RETURN(auto st, db.Prepare("SELECT ... WHERE id = ?1"));
//   st.Bind(1, id);
//   PM_ASSIGN_OR_RETURN(bool row, st.Step());
// Parameters count from 1, columns from 0. A parameter left unbound is NULL.
// Not thread-safe.
class Statement {
 public:
  explicit Statement(std::unique_ptr<internal::StatementImpl> impl);
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  ~Statement();

  Statement& Bind(int index, int64_t value);
  Statement& Bind(int index, int value) { return Bind(index, static_cast<int64_t>(value)); }
  Statement& Bind(int index, double value);
  Statement& Bind(int index, std::string_view text);  // TEXT, copied
  Statement& Bind(int index, const char* text) { return Bind(index, std::string_view(text)); }
  Statement& Bind(int index, const std::string& text) {
    return Bind(index, std::string_view(text));
  }
  Statement& BindBlob(int index, std::string_view bytes);  // BLOB / bytea, copied
  Statement& BindNull(int index);
  // TEXT or NULL.
  Statement& Bind(int index, const std::optional<std::string>& text);

  // Advances: true if a row is available, false when done.
  Result<bool> Step();
  // Steps to completion, ignoring rows (for INSERT/UPDATE/DELETE).
  Status Run();
  // Makes the statement runnable again; bindings are cleared.
  void Reset();

  int ColumnCount() const;  // columns of the statement's rows
  bool IsNull(int column) const;
  int64_t ColumnInt64(int column) const;  // a boolean column reads as 0 or 1
  double ColumnDouble(int column) const;
  std::string ColumnText(int column) const;
  std::string ColumnBlob(int column) const;
  std::optional<std::string> ColumnOptionalText(int column) const;
  std::optional<int64_t> ColumnOptionalInt64(int column) const;

 private:
  std::unique_ptr<internal::StatementImpl> impl_;
};

// An open transaction; rolled back on destruction unless Commit() succeeded.
class Transaction {
 public:
  enum class Mode {
    // For reads: SQLite BEGIN DEFERRED; PostgreSQL REPEATABLE READ (one
    // snapshot, as a WAL reader has).
    kDeferred,
    // For writes: takes the escrow's one write lock up front, so writers are
    // serialised across connections and processes (SQLite BEGIN IMMEDIATE;
    // PostgreSQL a transaction-scoped advisory lock).
    kImmediate,
  };
  static Result<Transaction> Begin(Database& db, Mode mode);

  Transaction(Transaction&& other) noexcept;
  Transaction& operator=(Transaction&&) = delete;
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  ~Transaction();

  // A failed COMMIT is rolled back. When the backend cannot tell whether the
  // commit happened (SQLite: the fsync of the write-ahead log failed;
  // PostgreSQL: the connection was lost during COMMIT), the message starts
  // with kCommitOutcomeUnknown.
  Status Commit();
  // Explicit rollback; the destructor does the same, ignoring errors.
  Status Rollback();

 private:
  explicit Transaction(Database* db) : db_(db) {}
  Database* db_;  // null once committed or rolled back
};

// How the message of a commit that may or may not have happened begins
// (Transaction::Commit).
extern const char kCommitOutcomeUnknown[];

}  // namespace pointmark::storage
