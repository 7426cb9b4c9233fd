// What a SQL backend implements behind storage/database.h. Internal to the
// storage layer: the stores see Database, Statement and Transaction only.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "base/status.h"
#include "storage/database.h"

namespace pointmark::storage::internal {

class StatementImpl {
 public:
  virtual ~StatementImpl() = default;
  // Binding errors are remembered and returned by the next Step().
  virtual void BindInt64(int index, int64_t value) = 0;
  virtual void BindDouble(int index, double value) = 0;
  virtual void BindText(int index, std::string_view text) = 0;
  virtual void BindBlob(int index, std::string_view bytes) = 0;
  virtual void BindNull(int index) = 0;
  virtual Result<bool> Step() = 0;
  virtual void Reset() = 0;
  virtual int ColumnCount() const = 0;
  virtual bool IsNull(int column) const = 0;
  virtual int64_t ColumnInt64(int column) const = 0;
  virtual double ColumnDouble(int column) const = 0;
  virtual std::string ColumnText(int column) const = 0;
  virtual std::string ColumnBlob(int column) const = 0;
};

class Connection {
 public:
  virtual ~Connection() = default;
  virtual Backend backend() const = 0;
  virtual const std::string& name() const = 0;
  virtual Status Exec(std::string_view sql) = 0;
  virtual Result<std::unique_ptr<StatementImpl>> Prepare(std::string_view sql) = 0;
  virtual Status Begin(Transaction::Mode mode) = 0;
  // Commits; on failure the transaction is rolled back and the Status says
  // (kCommitOutcomeUnknown) when the outcome cannot be known.
  virtual Status Commit() = 0;
  virtual Status Rollback() = 0;
  virtual bool in_transaction() const = 0;
  virtual int64_t total_changes() const = 0;
  virtual Result<int64_t> SchemaVersion() = 0;
  virtual Status SetSchemaVersion(int64_t version) = 0;
  virtual Status SetQueryOnly(bool on) = 0;
};

}  // namespace pointmark::storage::internal
