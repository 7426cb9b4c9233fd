// The PostgreSQL backend of storage/database.h (libpq): several servers on one
// database. Statements are sent with PQexecParams (text results, bytea
// decoded from hex); SQL's ?N parameters become $M in order of appearance, so
// a statement may name parameters it does not use, as SQLite allows.
#include <libpq-fe.h>

#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <utility>
#include <vector>

#include "storage/database.h"
#include "storage/database_driver.h"

namespace pointmark::storage {
namespace {

constexpr unsigned kBoolOid = 16;
constexpr unsigned kByteaOid = 17;
constexpr unsigned kInt8Oid = 20;
constexpr unsigned kFloat8Oid = 701;

// The escrow's one write lock (Transaction::Mode::kImmediate): a
// transaction-scoped advisory lock on this key ("pmescrow").
constexpr char kWriteLockSql[] = "SELECT pg_advisory_xact_lock(7002941458117275511)";

std::string TrimNewlines(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

// The Status for a failed statement: SQLSTATE classes as database.h describes.
Status PgError(PGconn* conn, const PGresult* r, std::string_view context) {
  std::string msg(context);
  msg += ": ";
  const char* state = r != nullptr ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  msg += TrimNewlines(r != nullptr && *PQresultErrorMessage(r) != '\0' ? PQresultErrorMessage(r)
                                                                       : PQerrorMessage(conn));
  if (PQstatus(conn) == CONNECTION_BAD) return Unavailable("connection lost: " + msg);
  if (state == nullptr) return Internal(std::move(msg));
  const std::string_view code(state);
  if (code == "23505") return AlreadyExists(std::move(msg));
  if (code.substr(0, 2) == "23") return FailedPrecondition(std::move(msg));
  if (code == "40001" || code == "40P01" || code == "55P03" || code == "57014" ||
      code.substr(0, 2) == "08" || code.substr(0, 3) == "57P") {
    return Unavailable(std::move(msg));
  }
  if (code.substr(0, 2) == "53") return ResourceExhausted(std::move(msg));
  if (code == "XX001" || code == "XX002") return DataLoss(std::move(msg));
  if (code == "25006") return FailedPrecondition(std::move(msg));  // read-only transaction
  return Internal(std::move(msg));
}

struct ResultDeleter {
  void operator()(PGresult* r) const { PQclear(r); }
};
using ResultPtr = std::unique_ptr<PGresult, ResultDeleter>;

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// bytea in PostgreSQL's hex output format ("\x0a1b..."), as bytes.
std::string DecodeBytea(const char* text, int length) {
  if (length < 2 || text[0] != '\\' || text[1] != 'x') return std::string(text, length);
  std::string out;
  out.reserve((length - 2) / 2);
  for (int i = 2; i + 1 < length; i += 2) {
    const int hi = HexValue(text[i]), lo = HexValue(text[i + 1]);
    if (hi < 0 || lo < 0) break;
    out.push_back(static_cast<char>(hi * 16 + lo));
  }
  return out;
}

// ?N (and bare ?) outside quotes become $M, M counting distinct parameters in
// order of appearance; `slots[N]` is M, or 0 when ?N does not occur.
std::string TranslateParameters(std::string_view sql, std::vector<int>* slots) {
  std::string out;
  out.reserve(sql.size() + 8);
  std::map<int, int> assigned;
  int next_bare = 1;
  char quote = 0;
  for (size_t i = 0; i < sql.size(); ++i) {
    const char c = sql[i];
    if (quote != 0) {
      out.push_back(c);
      if (c == quote) quote = 0;
      continue;
    }
    if (c == '\'' || c == '"') {
      quote = c;
      out.push_back(c);
      continue;
    }
    if (c != '?') {
      out.push_back(c);
      continue;
    }
    int n = 0;
    size_t j = i + 1;
    while (j < sql.size() && sql[j] >= '0' && sql[j] <= '9' && n < 100000) {
      n = n * 10 + (sql[j] - '0');
      ++j;
    }
    if (j == i + 1) n = next_bare;
    next_bare = n + 1;
    i = j - 1;
    auto [it, inserted] = assigned.emplace(n, static_cast<int>(assigned.size()) + 1);
    out += "$" + std::to_string(it->second);
  }
  int highest = assigned.empty() ? 0 : assigned.rbegin()->first;
  slots->assign(highest + 1, 0);
  for (const auto& [n, m] : assigned) (*slots)[n] = m;
  return out;
}

class PgConnection;

class PgStatement final : public internal::StatementImpl {
 public:
  PgStatement(PgConnection* connection, std::string sql, std::vector<int> slots, int count)
      : connection_(connection),
        sql_(std::move(sql)),
        slots_(std::move(slots)),
        values_(count),
        is_null_(count, 1),
        formats_(count, 0),
        types_(count, 0) {}

  void BindInt64(int index, int64_t value) override {
    Set(index, std::to_string(value), 0, kInt8Oid);
  }
  void BindDouble(int index, double value) override {
    if (std::isnan(value)) return Set(index, "NaN", 0, kFloat8Oid);
    if (std::isinf(value)) return Set(index, value > 0 ? "Infinity" : "-Infinity", 0, kFloat8Oid);
    char buf[64];
    auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), value);  // shortest round trip
    Set(index, std::string(buf, ec == std::errc() ? end : buf), 0, kFloat8Oid);
  }
  void BindText(int index, std::string_view text) override {
    if (text.find('\0') != std::string_view::npos) {
      Fail(InvalidArgument("bind parameter " + std::to_string(index) +
                           ": text holds a NUL byte, which PostgreSQL text cannot store"));
      return;
    }
    Set(index, std::string(text), 0, 0);
  }
  void BindBlob(int index, std::string_view bytes) override {
    Set(index, std::string(bytes), 1, kByteaOid);
  }
  void BindNull(int index) override {
    const int slot = Slot(index);
    if (slot > 0) is_null_[slot - 1] = 1;
  }

  Result<bool> Step() override;

  void Reset() override {
    result_.reset();
    executed_ = false;
    row_ = -1;
    bind_error_ = Status::Ok();
    std::fill(is_null_.begin(), is_null_.end(), 1);
  }

  int ColumnCount() const override { return result_ != nullptr ? PQnfields(result_.get()) : 0; }
  bool IsNull(int column) const override {
    return !Valid(column) || PQgetisnull(result_.get(), row_, column) != 0;
  }
  int64_t ColumnInt64(int column) const override {
    if (IsNull(column)) return 0;
    const char* v = PQgetvalue(result_.get(), row_, column);
    if (PQftype(result_.get(), column) == kBoolOid) return v[0] == 't' ? 1 : 0;
    return std::strtoll(v, nullptr, 10);
  }
  double ColumnDouble(int column) const override {
    if (IsNull(column)) return 0.0;
    return std::strtod(PQgetvalue(result_.get(), row_, column), nullptr);
  }
  std::string ColumnText(int column) const override { return ColumnBlob(column); }
  std::string ColumnBlob(int column) const override {
    if (IsNull(column)) return std::string();
    const char* v = PQgetvalue(result_.get(), row_, column);
    const int n = PQgetlength(result_.get(), row_, column);
    if (PQftype(result_.get(), column) == kByteaOid) return DecodeBytea(v, n);
    return std::string(v, n);
  }

 private:
  int Slot(int index) {
    if (index < 1 || index >= static_cast<int>(slots_.size())) {
      Fail(InvalidArgument("bind parameter " + std::to_string(index) +
                           ": column index out of range"));
      return 0;
    }
    return slots_[index];  // 0: named by no ?N of this statement
  }
  void Set(int index, std::string value, int format, unsigned type) {
    const int slot = Slot(index);
    if (slot == 0) return;
    values_[slot - 1] = std::move(value);
    is_null_[slot - 1] = 0;
    formats_[slot - 1] = format;
    types_[slot - 1] = type;
  }
  void Fail(Status s) {
    if (bind_error_.ok()) bind_error_ = std::move(s);
  }
  bool Valid(int column) const {
    return result_ != nullptr && row_ >= 0 && row_ < PQntuples(result_.get()) && column >= 0 &&
           column < PQnfields(result_.get());
  }

  PgConnection* connection_;
  std::string sql_;
  std::vector<int> slots_;
  std::vector<std::string> values_;
  std::vector<char> is_null_;
  std::vector<int> formats_;
  std::vector<unsigned> types_;
  Status bind_error_;
  ResultPtr result_;
  bool executed_ = false;
  int row_ = -1;
};

class PgConnection final : public internal::Connection {
 public:
  PgConnection(PGconn* conn, std::string name) : conn_(conn), name_(std::move(name)) {}
  ~PgConnection() override { PQfinish(conn_); }

  Backend backend() const override { return Backend::kPostgres; }
  const std::string& name() const override { return name_; }
  PGconn* conn() { return conn_; }

  // A connection lost between transactions is reopened, so a replica
  // outlives a database restart; inside a transaction the loss is an error.
  void ReconnectIfLost() {
    if (PQstatus(conn_) == CONNECTION_BAD && !in_transaction()) {
      PQreset(conn_);
      if (PQstatus(conn_) == CONNECTION_OK) (void)Reconfigure();
    }
  }

  // The session settings every connection has (Database::OpenPostgres), again
  // after a reconnect, which starts a new session.
  Status Configure(int lock_timeout_ms) {
    lock_timeout_ms_ = lock_timeout_ms;
    return Reconfigure();
  }
  Status Reconfigure() {
    PM_RETURN_IF_ERROR(Exec("SET lock_timeout = " + std::to_string(lock_timeout_ms_) +
                            "; SET client_min_messages = warning; SET TIME ZONE 'UTC'"));
    if (read_only_session_) {
      PM_RETURN_IF_ERROR(Exec("SET SESSION CHARACTERISTICS AS TRANSACTION READ ONLY"));
    }
    return Status::Ok();
  }

  Status Exec(std::string_view sql) override {
    ReconnectIfLost();
    ResultPtr r(PQexec(conn_, std::string(sql).c_str()));
    const ExecStatusType st = r != nullptr ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
    if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) return PgError(conn_, r.get(), "exec");
    CountChanges(r.get());
    return Status::Ok();
  }

  Result<std::unique_ptr<internal::StatementImpl>> Prepare(std::string_view sql) override {
    if (sql.find_first_not_of(" \t\r\n") == std::string_view::npos) {
      return InvalidArgument("prepare: empty SQL");
    }
    std::vector<int> slots;
    std::string translated = TranslateParameters(sql, &slots);
    int count = 0;
    for (int m : slots) count = std::max(count, m);
    return std::unique_ptr<internal::StatementImpl>(
        new PgStatement(this, std::move(translated), std::move(slots), count));
  }

  Status Begin(Transaction::Mode mode) override {
    const char* begin = mode == Transaction::Mode::kDeferred
                            ? "BEGIN ISOLATION LEVEL REPEATABLE READ"
                            : "BEGIN ISOLATION LEVEL READ COMMITTED";
    Status begun = Exec(begin);
    if (!begun.ok() && PQstatus(conn_) == CONNECTION_BAD) {
      // libpq sees a dropped connection (a database restart, a failover)
      // only when it next uses it. Nothing has run in this transaction yet,
      // so reconnecting and beginning again is safe.
      PQreset(conn_);
      if (PQstatus(conn_) != CONNECTION_OK) return begun;
      PM_RETURN_IF_ERROR(Reconfigure());
      begun = Exec(begin);
    }
    PM_RETURN_IF_ERROR(begun);
    if (mode == Transaction::Mode::kDeferred) return Status::Ok();
    Status locked = Exec(kWriteLockSql);
    if (!locked.ok()) {
      (void)Rollback();
      return locked.WithContext("the escrow's write lock");
    }
    return Status::Ok();
  }

  Status Commit() override {
    ResultPtr r(PQexec(conn_, "COMMIT"));
    const ExecStatusType st = r != nullptr ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
    if (st == PGRES_COMMAND_OK) {
      // COMMIT of a transaction that had failed answers ROLLBACK.
      if (std::strcmp(PQcmdStatus(r.get()), "ROLLBACK") == 0) {
        return Internal("commit: the transaction had failed and was rolled back");
      }
      return Status::Ok();
    }
    if (PQstatus(conn_) == CONNECTION_BAD) {
      // The server may have committed before the connection went away.
      return PgError(conn_, r.get(), kCommitOutcomeUnknown);
    }
    Status s = PgError(conn_, r.get(), "commit");
    if (in_transaction()) (void)Rollback();
    return s;
  }

  Status Rollback() override {
    if (PQstatus(conn_) == CONNECTION_BAD) return Status::Ok();  // the server rolled it back
    ResultPtr r(PQexec(conn_, "ROLLBACK"));
    if (r == nullptr || PQresultStatus(r.get()) != PGRES_COMMAND_OK) {
      return PgError(conn_, r.get(), "rollback");
    }
    return Status::Ok();
  }

  bool in_transaction() const override {
    const PGTransactionStatusType t = PQtransactionStatus(conn_);
    return t == PQTRANS_INTRANS || t == PQTRANS_INERROR || t == PQTRANS_ACTIVE;
  }
  int64_t total_changes() const override { return changes_; }

  Result<int64_t> SchemaVersion() override {
    // No error inside a transaction for a missing table: that would abort it.
    // And not to_regclass: it answers from this backend's catalog cache,
    // which may still say "no such table" after another server created it
    // while we waited for the write lock (an advisory lock processes no
    // catalog invalidations). A query of pg_class reads it afresh.
    PM_ASSIGN_OR_RETURN(
        std::unique_ptr<internal::StatementImpl> exists,
        Prepare("SELECT EXISTS (SELECT 1 FROM pg_catalog.pg_class c JOIN pg_catalog.pg_namespace n "
                "ON n.oid = c.relnamespace WHERE c.relname = 'schema_version' AND "
                "n.nspname = current_schema())"));
    PM_ASSIGN_OR_RETURN(bool row, exists->Step());
    if (!row || exists->ColumnInt64(0) == 0) return 0;
    PM_ASSIGN_OR_RETURN(std::unique_ptr<internal::StatementImpl> st,
                        Prepare("SELECT COALESCE(MAX(version), 0) FROM schema_version"));
    PM_ASSIGN_OR_RETURN(row, st->Step());
    return row ? st->ColumnInt64(0) : 0;
  }
  Status SetSchemaVersion(int64_t version) override {
    return Exec(
        "CREATE TABLE IF NOT EXISTS schema_version (version BIGINT NOT NULL); "
        "DELETE FROM schema_version; INSERT INTO schema_version (version) VALUES (" +
        std::to_string(version) + ")");
  }
  Status SetQueryOnly(bool on) override {
    // SET TRANSACTION lasts for its transaction only: nothing to lift after it.
    if (in_transaction()) return on ? Exec("SET TRANSACTION READ ONLY") : Status::Ok();
    if (on == read_only_session_) return Status::Ok();
    PM_RETURN_IF_ERROR(Exec(on ? "SET SESSION CHARACTERISTICS AS TRANSACTION READ ONLY"
                               : "SET SESSION CHARACTERISTICS AS TRANSACTION READ WRITE"));
    read_only_session_ = on;
    return Status::Ok();
  }

  void CountChanges(const PGresult* r) {
    const char* status = PQcmdStatus(const_cast<PGresult*>(r));
    if (std::strncmp(status, "INSERT", 6) != 0 && std::strncmp(status, "UPDATE", 6) != 0 &&
        std::strncmp(status, "DELETE", 6) != 0) {
      return;
    }
    changes_ += std::strtoll(PQcmdTuples(const_cast<PGresult*>(r)), nullptr, 10);
  }

 private:
  PGconn* conn_;
  std::string name_;
  int64_t changes_ = 0;
  int lock_timeout_ms_ = 5000;
  bool read_only_session_ = false;
};

Result<bool> PgStatement::Step() {
  if (!bind_error_.ok()) return bind_error_;
  if (!executed_) {
    connection_->ReconnectIfLost();
    std::vector<const char*> values(values_.size());
    std::vector<int> lengths(values_.size());
    for (size_t i = 0; i < values_.size(); ++i) {
      values[i] = is_null_[i] ? nullptr : values_[i].data();
      lengths[i] = static_cast<int>(values_[i].size());
    }
    PGconn* conn = connection_->conn();
    result_.reset(PQexecParams(conn, sql_.c_str(), static_cast<int>(values_.size()), types_.data(),
                               values.data(), lengths.data(), formats_.data(), 0));
    executed_ = true;
    row_ = -1;
    const ExecStatusType st =
        result_ != nullptr ? PQresultStatus(result_.get()) : PGRES_FATAL_ERROR;
    if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) {
      Status s = PgError(conn, result_.get(), "step '" + sql_.substr(0, 60) + "'");
      result_.reset();
      return s;
    }
    connection_->CountChanges(result_.get());
  }
  if (result_ == nullptr) return false;
  ++row_;
  return row_ < PQntuples(result_.get());
}

// "postgresql://user@host:port/db", never the password.
std::string Describe(PGconn* conn) {
  std::string out = "postgresql://";
  const char* user = PQuser(conn);
  if (user != nullptr && *user != '\0') out += std::string(user) + "@";
  const char* host = PQhost(conn);
  out += host != nullptr ? host : "";
  const char* port = PQport(conn);
  if (port != nullptr && *port != '\0') out += ":" + std::string(port);
  const char* db = PQdb(conn);
  out += "/" + std::string(db != nullptr ? db : "");
  return out;
}

}  // namespace

Result<Database> Database::OpenPostgres(const std::string& url, const DatabaseOptions& options) {
  PGconn* conn = PQconnectdb(url.c_str());
  if (conn == nullptr) return ResourceExhausted("libpq could not allocate a connection");
  if (PQstatus(conn) != CONNECTION_OK) {
    std::string msg = TrimNewlines(PQerrorMessage(conn));
    PQfinish(conn);
    // libpq's message names host and port, not the password.
    return Unavailable("connect to PostgreSQL: " + msg);
  }
  auto connection = std::make_unique<PgConnection>(conn, Describe(conn));
  PgConnection& c = *connection;
  Database db(std::move(connection));
  PM_RETURN_IF_ERROR(c.Configure(options.busy_timeout_ms));
  PM_ASSIGN_OR_RETURN(std::string encoding, db.QueryText("SHOW server_encoding"));
  if (encoding != "UTF8") {
    return FailedPrecondition(c.name() + ": server_encoding is " + encoding +
                              ", needs UTF8 (createdb -E UTF8)");
  }
  return db;
}

}  // namespace pointmark::storage
