// Versioned schema migrations for the escrow database.
//
// The schema version is PRAGMA user_version. Migrations form an ordered list
// with versions 1, 2, 3, ...; each one not yet applied runs in its own
// BEGIN IMMEDIATE transaction together with the user_version bump, so a
// failing migration leaves the database at the previous version. A database
// newer than the binary is refused with kFailedPrecondition.
// The full schema is specified in docs/storage.md.
#pragma once

#include <span>

#include "base/status.h"
#include "storage/sqlite.h"

namespace pointmark::storage {

struct Migration {
  int version;      // 1-based, strictly increasing by 1 along the list
  const char* sql;  // one or more statements
};

// The escrow's migrations, oldest first.
std::span<const Migration> EscrowMigrations();
// The version a fully migrated escrow database has (= EscrowMigrations().back().version).
int EscrowSchemaVersion();

// Applies the migrations of `migrations` above the database's user_version.
// Idempotent: a database already at the last version is left untouched.
Status ApplyMigrations(Database& db, std::span<const Migration> migrations);

}  // namespace pointmark::storage
