// Versioned schema migrations for the escrow database.
//
// The schema version is Database::SchemaVersion (SQLite: PRAGMA user_version).
// Migrations form an ordered list with versions 1, 2, 3, ...; each one not yet
// applied runs in its own write transaction (Transaction::Mode::kImmediate:
// one migrating process at a time) together with the version bump, so a
// failing migration leaves the database at the previous version. A database
// newer than the binary is refused with kFailedPrecondition.
// The full schema is specified in docs/storage.md.
#pragma once

#include <span>

#include "base/status.h"
#include "storage/database.h"

namespace pointmark::storage {

struct Migration {
  int version;      // 1-based, strictly increasing by 1 along the list
  const char* sql;  // one or more statements (SQLite)
  // The same change in PostgreSQL's dialect; null: `sql` serves both.
  const char* postgres = nullptr;
};

// The escrow's migrations, oldest first.
std::span<const Migration> EscrowMigrations();
// The version a fully migrated escrow database has (= EscrowMigrations().back().version).
int EscrowSchemaVersion();

// Applies the migrations of `migrations` above the database's schema version.
// Idempotent: a database already at the last version is left untouched.
Status ApplyMigrations(Database& db, std::span<const Migration> migrations);

}  // namespace pointmark::storage
