// Copies an SQLite escrow's rows into an empty PostgreSQL database, for
// `pointmark-server migrate` (docs/storage.md, "Moving to PostgreSQL").
//
// The rows are copied as they are: sealed keys, token digests and the audit
// chain's MACs depend on the master key only, not on the backend, so the
// same master key opens the copy. The blobs stay where they are (DATA_DIR/
// blobs); servers on the copy use the same data dir with --database.
//
// The source is opened as an Escrow (its LOCK held throughout: no server may
// run on it), the target must hold no escrow yet, and the copy is one
// transaction. Afterwards it is checked: every table's row count equal, the
// target's audit chain verified under the master key, and its head equal to
// the source's.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "base/status.h"
#include "storage/audit_log.h"
#include "storage/master_key.h"

namespace pointmark::storage {

struct EscrowCopyReport {
  std::vector<std::pair<std::string, int64_t>> rows;  // (table, rows copied), in copy order
  AuditHead audit_head;                               // the same in source and target
  int64_t audit_entries = 0;                          // verified in the target
};

Result<EscrowCopyReport> CopyEscrowToPostgres(const std::string& data_dir,
                                              const std::string& database_url,
                                              const MasterKey& master_key);

}  // namespace pointmark::storage
