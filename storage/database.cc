#include "storage/database.h"

#include <utility>

#include "storage/database_driver.h"

namespace pointmark::storage {

const char* BackendName(Backend backend) {
  switch (backend) {
    case Backend::kSqlite:
      return "sqlite";
    case Backend::kPostgres:
      return "postgresql";
  }
  return "unknown";
}

const char kCommitOutcomeUnknown[] =
    "commit outcome unknown (the database could not confirm the commit: the change may or may "
    "not be durable, and may appear after a restart; retry idempotently)";

// ---------------------------------------------------------------- Database

Database::Database(std::unique_ptr<internal::Connection> connection)
    : connection_(std::move(connection)) {}
Database::Database(Database&& other) noexcept = default;
Database& Database::operator=(Database&& other) noexcept = default;
Database::~Database() = default;

Status Database::Exec(std::string_view sql) { return connection_->Exec(sql); }

Result<Statement> Database::Prepare(std::string_view sql) {
  PM_ASSIGN_OR_RETURN(std::unique_ptr<internal::StatementImpl> impl, connection_->Prepare(sql));
  return Statement(std::move(impl));
}

// Both run the statement to its end after reading the value: a statement in
// autocommit mode commits only when it finishes, so finishing it early would
// drop a failed commit's error.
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

Result<int64_t> Database::SchemaVersion() { return connection_->SchemaVersion(); }
Status Database::SetSchemaVersion(int64_t version) {
  return connection_->SetSchemaVersion(version);
}
Status Database::SetQueryOnly(bool on) { return connection_->SetQueryOnly(on); }
int64_t Database::total_changes() const { return connection_->total_changes(); }
bool Database::in_transaction() const { return connection_->in_transaction(); }
Backend Database::backend() const { return connection_->backend(); }
const std::string& Database::path() const { return connection_->name(); }

// ---------------------------------------------------------------- Statement

Statement::Statement(std::unique_ptr<internal::StatementImpl> impl) : impl_(std::move(impl)) {}
Statement::Statement(Statement&& other) noexcept = default;
Statement& Statement::operator=(Statement&& other) noexcept = default;
Statement::~Statement() = default;

Statement& Statement::Bind(int index, int64_t value) {
  impl_->BindInt64(index, value);
  return *this;
}
Statement& Statement::Bind(int index, double value) {
  impl_->BindDouble(index, value);
  return *this;
}
Statement& Statement::Bind(int index, std::string_view text) {
  impl_->BindText(index, text);
  return *this;
}
Statement& Statement::BindBlob(int index, std::string_view bytes) {
  impl_->BindBlob(index, bytes);
  return *this;
}
Statement& Statement::BindNull(int index) {
  impl_->BindNull(index);
  return *this;
}
Statement& Statement::Bind(int index, const std::optional<std::string>& text) {
  return text.has_value() ? Bind(index, std::string_view(*text)) : BindNull(index);
}

Result<bool> Statement::Step() { return impl_->Step(); }

Status Statement::Run() {
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, Step());
    if (!row) return Status::Ok();
  }
}

void Statement::Reset() { impl_->Reset(); }
int Statement::ColumnCount() const { return impl_->ColumnCount(); }
bool Statement::IsNull(int column) const { return impl_->IsNull(column); }
int64_t Statement::ColumnInt64(int column) const { return impl_->ColumnInt64(column); }
double Statement::ColumnDouble(int column) const { return impl_->ColumnDouble(column); }
std::string Statement::ColumnText(int column) const { return impl_->ColumnText(column); }
std::string Statement::ColumnBlob(int column) const { return impl_->ColumnBlob(column); }
std::optional<std::string> Statement::ColumnOptionalText(int column) const {
  if (IsNull(column)) return std::nullopt;
  return ColumnText(column);
}
std::optional<int64_t> Statement::ColumnOptionalInt64(int column) const {
  if (IsNull(column)) return std::nullopt;
  return ColumnInt64(column);
}

// ---------------------------------------------------------------- Transaction

Result<Transaction> Transaction::Begin(Database& db, Mode mode) {
  PM_RETURN_IF_ERROR(db.connection().Begin(mode));
  return Transaction(&db);
}

Transaction::Transaction(Transaction&& other) noexcept : db_(std::exchange(other.db_, nullptr)) {}

Transaction::~Transaction() {
  if (db_ != nullptr) (void)Rollback();
}

Status Transaction::Commit() {
  if (db_ == nullptr) return FailedPrecondition("transaction already finished");
  return std::exchange(db_, nullptr)->connection().Commit();
}

Status Transaction::Rollback() {
  if (db_ == nullptr) return FailedPrecondition("transaction already finished");
  Database* db = std::exchange(db_, nullptr);
  if (!db->in_transaction()) return Status::Ok();  // already rolled back (e.g. on I/O error)
  return db->connection().Rollback();
}

}  // namespace pointmark::storage
