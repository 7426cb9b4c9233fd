#include "storage/schema.h"

#include <string>

namespace pointmark::storage {
namespace {

// Version 1: the initial escrow schema (docs/storage.md, "Schema v1").
constexpr char kSchemaV1[] = R"sql(
CREATE TABLE meta (
  key   TEXT PRIMARY KEY,
  value BLOB NOT NULL
) WITHOUT ROWID;

CREATE TABLE key_versions (
  id            INTEGER PRIMARY KEY,
  name          TEXT    NOT NULL,
  version       INTEGER NOT NULL CHECK (version >= 1),
  state         TEXT    NOT NULL CHECK (state IN ('active', 'disabled')),
  is_primary    INTEGER NOT NULL CHECK (is_primary IN (0, 1)),
  created_at_us INTEGER NOT NULL,
  sealed        BLOB    NOT NULL,
  UNIQUE (name, version)
);
CREATE UNIQUE INDEX key_versions_primary ON key_versions (name) WHERE is_primary = 1;

CREATE TABLE tokens (
  seq           INTEGER PRIMARY KEY AUTOINCREMENT,
  id            TEXT    NOT NULL UNIQUE,
  name          TEXT    NOT NULL,
  role          TEXT    NOT NULL CHECK (role IN ('pipeline', 'legal', 'admin')),
  token_hash    BLOB    NOT NULL UNIQUE CHECK (length(token_hash) = 32),
  created_at_us INTEGER NOT NULL,
  revoked_at_us INTEGER
);

CREATE TABLE assets (
  seq             INTEGER PRIMARY KEY AUTOINCREMENT,
  id              TEXT    NOT NULL UNIQUE,
  external_id     TEXT    UNIQUE,
  name            TEXT    NOT NULL,
  recipient       TEXT    NOT NULL,
  input_format    TEXT    NOT NULL,
  input_sha256    TEXT    NOT NULL CHECK (length(input_sha256) = 64),
  original_blob   TEXT    NOT NULL CHECK (length(original_blob) = 64),
  marked_blob     TEXT    NOT NULL CHECK (length(marked_blob) = 64),
  record_blob     TEXT    NOT NULL CHECK (length(record_blob) = 64),
  key_name        TEXT    NOT NULL,
  key_version     INTEGER NOT NULL,
  params_json     TEXT    NOT NULL,
  distortion_json TEXT    NOT NULL,
  point_count     INTEGER NOT NULL CHECK (point_count >= 0),
  created_at_us   INTEGER NOT NULL,
  FOREIGN KEY (key_name, key_version) REFERENCES key_versions (name, version)
);
CREATE INDEX assets_by_recipient ON assets (recipient, seq);
CREATE INDEX assets_by_key ON assets (key_name, seq);

CREATE TABLE asset_patch_cache (
  asset_id    TEXT    NOT NULL REFERENCES assets (id),
  patch_index INTEGER NOT NULL CHECK (patch_index >= 0),
  blob_hash   TEXT    NOT NULL CHECK (length(blob_hash) = 64),
  PRIMARY KEY (asset_id, patch_index)
) WITHOUT ROWID;

CREATE TABLE claims (
  seq                 INTEGER PRIMARY KEY AUTOINCREMENT,
  id                  TEXT    NOT NULL UNIQUE,
  asset_id            TEXT    NOT NULL REFERENCES assets (id),
  created_at_us       INTEGER NOT NULL,
  caller              TEXT    NOT NULL,
  suspect_sha256      TEXT    NOT NULL CHECK (length(suspect_sha256) = 64),
  decision            TEXT    NOT NULL CHECK (decision IN ('present', 'absent')),
  p_value             REAL    NOT NULL,
  c_hat               REAL    NOT NULL,
  report_json         TEXT    NOT NULL,
  registration_method TEXT    NOT NULL
);
CREATE INDEX claims_by_asset ON claims (asset_id, seq);
CREATE INDEX claims_by_time ON claims (created_at_us);

CREATE TABLE audit_log (
  seq        INTEGER PRIMARY KEY,
  time_us    INTEGER NOT NULL,
  caller     TEXT    NOT NULL,
  rpc        TEXT    NOT NULL,
  object     TEXT    NOT NULL,
  result     TEXT    NOT NULL,
  prev_hash  BLOB    NOT NULL,
  entry_hash BLOB    NOT NULL,
  mac        BLOB    NOT NULL
);
CREATE INDEX audit_by_caller ON audit_log (caller, time_us);

INSERT INTO meta (key, value) VALUES ('blob_layout', '1');
)sql";

// Version 2: what core derives from an asset once and keeps (the
// original's registration features; later the identify signature), one blob
// per (asset, kind). Assets embedded before it get their rows lazily, when a
// call first needs them (docs/storage.md, "Schema v2").
constexpr char kSchemaV2[] = R"sql(
CREATE TABLE asset_derived (
  asset_id  TEXT NOT NULL REFERENCES assets (id),
  kind      TEXT NOT NULL CHECK (kind IN ('registration_features', 'identify_signature')),
  blob_hash TEXT NOT NULL CHECK (length(blob_hash) = 64),
  PRIMARY KEY (asset_id, kind)
) WITHOUT ROWID;
)sql";

// Version 3: one mark per copy (docs/storage.md, "Schema v3"). Each asset
// row keeps its copy nonce (hex, as in its record; NULL for assets marked
// before, whose records have none), and the copies of one original are found
// by its blob, so that Trace reads rows, not records.
constexpr char kSchemaV3[] = R"sql(
ALTER TABLE assets ADD COLUMN copy_nonce TEXT CHECK (copy_nonce IS NULL OR length(copy_nonce) = 32);
CREATE INDEX assets_by_original ON assets (original_blob, seq);
)sql";

// Version 4: signed claims (docs/storage.md, "Schema v4"). The server's
// Ed25519 evidence keys, and per claim the canonical payload it signed, the
// signature and the key version; NULL for claims recorded before.
constexpr char kSchemaV4[] = R"sql(
CREATE TABLE evidence_keys (
  version       INTEGER PRIMARY KEY CHECK (version >= 1),
  public_key    BLOB    NOT NULL CHECK (length(public_key) = 32),
  sealed        BLOB    NOT NULL,
  created_at_us INTEGER NOT NULL
);
ALTER TABLE claims ADD COLUMN payload TEXT;
ALTER TABLE claims ADD COLUMN signature BLOB CHECK (signature IS NULL OR length(signature) = 64);
ALTER TABLE claims ADD COLUMN evidence_key_version INTEGER REFERENCES evidence_keys (version);
)sql";

// The same versions in PostgreSQL's dialect: BIGINT for SQLite's 64-bit
// INTEGER, BYTEA for BLOB, DOUBLE PRECISION for REAL, identity columns for
// AUTOINCREMENT. Column names, constraints and indexes are SQLite's.
constexpr char kPostgresV1[] = R"sql(
CREATE TABLE meta (
  key   TEXT PRIMARY KEY,
  value BYTEA NOT NULL
);

CREATE TABLE key_versions (
  id            BIGINT  PRIMARY KEY,
  name          TEXT    NOT NULL,
  version       BIGINT  NOT NULL CHECK (version >= 1),
  state         TEXT    NOT NULL CHECK (state IN ('active', 'disabled')),
  is_primary    BIGINT  NOT NULL CHECK (is_primary IN (0, 1)),
  created_at_us BIGINT  NOT NULL,
  sealed        BYTEA   NOT NULL,
  UNIQUE (name, version)
);
CREATE UNIQUE INDEX key_versions_primary ON key_versions (name) WHERE is_primary = 1;

CREATE TABLE tokens (
  seq           BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
  id            TEXT    NOT NULL UNIQUE,
  name          TEXT    NOT NULL,
  role          TEXT    NOT NULL CHECK (role IN ('pipeline', 'legal', 'admin')),
  token_hash    BYTEA   NOT NULL UNIQUE CHECK (length(token_hash) = 32),
  created_at_us BIGINT  NOT NULL,
  revoked_at_us BIGINT
);

CREATE TABLE assets (
  seq             BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
  id              TEXT    NOT NULL UNIQUE,
  external_id     TEXT    UNIQUE,
  name            TEXT    NOT NULL,
  recipient       TEXT    NOT NULL,
  input_format    TEXT    NOT NULL,
  input_sha256    TEXT    NOT NULL CHECK (length(input_sha256) = 64),
  original_blob   TEXT    NOT NULL CHECK (length(original_blob) = 64),
  marked_blob     TEXT    NOT NULL CHECK (length(marked_blob) = 64),
  record_blob     TEXT    NOT NULL CHECK (length(record_blob) = 64),
  key_name        TEXT    NOT NULL,
  key_version     BIGINT  NOT NULL,
  params_json     TEXT    NOT NULL,
  distortion_json TEXT    NOT NULL,
  point_count     BIGINT  NOT NULL CHECK (point_count >= 0),
  created_at_us   BIGINT  NOT NULL,
  FOREIGN KEY (key_name, key_version) REFERENCES key_versions (name, version)
);
CREATE INDEX assets_by_recipient ON assets (recipient, seq);
CREATE INDEX assets_by_key ON assets (key_name, seq);

CREATE TABLE asset_patch_cache (
  asset_id    TEXT    NOT NULL REFERENCES assets (id),
  patch_index BIGINT  NOT NULL CHECK (patch_index >= 0),
  blob_hash   TEXT    NOT NULL CHECK (length(blob_hash) = 64),
  PRIMARY KEY (asset_id, patch_index)
);

CREATE TABLE claims (
  seq                 BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
  id                  TEXT    NOT NULL UNIQUE,
  asset_id            TEXT    NOT NULL REFERENCES assets (id),
  created_at_us       BIGINT  NOT NULL,
  caller              TEXT    NOT NULL,
  suspect_sha256      TEXT    NOT NULL CHECK (length(suspect_sha256) = 64),
  decision            TEXT    NOT NULL CHECK (decision IN ('present', 'absent')),
  p_value             DOUBLE PRECISION NOT NULL,
  c_hat               DOUBLE PRECISION NOT NULL,
  report_json         TEXT    NOT NULL,
  registration_method TEXT    NOT NULL
);
CREATE INDEX claims_by_asset ON claims (asset_id, seq);
CREATE INDEX claims_by_time ON claims (created_at_us);

CREATE TABLE audit_log (
  seq        BIGINT  PRIMARY KEY,
  time_us    BIGINT  NOT NULL,
  caller     TEXT    NOT NULL,
  rpc        TEXT    NOT NULL,
  object     TEXT    NOT NULL,
  result     TEXT    NOT NULL,
  prev_hash  BYTEA   NOT NULL,
  entry_hash BYTEA   NOT NULL,
  mac        BYTEA   NOT NULL
);
CREATE INDEX audit_by_caller ON audit_log (caller, time_us);

INSERT INTO meta (key, value) VALUES ('blob_layout', '1');
)sql";

constexpr char kPostgresV2[] = R"sql(
CREATE TABLE asset_derived (
  asset_id  TEXT NOT NULL REFERENCES assets (id),
  kind      TEXT NOT NULL CHECK (kind IN ('registration_features', 'identify_signature')),
  blob_hash TEXT NOT NULL CHECK (length(blob_hash) = 64),
  PRIMARY KEY (asset_id, kind)
);
)sql";

constexpr char kPostgresV3[] = R"sql(
ALTER TABLE assets ADD COLUMN copy_nonce TEXT CHECK (copy_nonce IS NULL OR length(copy_nonce) = 32);
CREATE INDEX assets_by_original ON assets (original_blob, seq);
)sql";

constexpr char kPostgresV4[] = R"sql(
CREATE TABLE evidence_keys (
  version       BIGINT  PRIMARY KEY CHECK (version >= 1),
  public_key    BYTEA   NOT NULL CHECK (length(public_key) = 32),
  sealed        BYTEA   NOT NULL,
  created_at_us BIGINT  NOT NULL
);
ALTER TABLE claims ADD COLUMN payload TEXT;
ALTER TABLE claims ADD COLUMN signature BYTEA CHECK (signature IS NULL OR length(signature) = 64);
ALTER TABLE claims ADD COLUMN evidence_key_version BIGINT REFERENCES evidence_keys (version);
)sql";

// Version 5: the eigenvector cache's size budget (docs/storage.md, "Schema
// v5"). Each cache row keeps its blob's size (NULL for rows written before),
// each asset with a cache when it was last used (embedded, or verified), so
// that the least recently used caches can be dropped to fit a budget, and
// each asset its patch count, which the cache rows no longer tell.
constexpr char kSchemaV5[] = R"sql(
ALTER TABLE asset_patch_cache ADD COLUMN bytes INTEGER CHECK (bytes IS NULL OR bytes >= 0);
ALTER TABLE assets ADD COLUMN patch_count INTEGER CHECK (patch_count IS NULL OR patch_count >= 0);
CREATE TABLE asset_cache_use (
  asset_id     TEXT    PRIMARY KEY REFERENCES assets (id),
  last_used_us INTEGER NOT NULL,
  uses         INTEGER NOT NULL CHECK (uses >= 0)
) WITHOUT ROWID;
CREATE INDEX asset_cache_use_by_time ON asset_cache_use (last_used_us);
)sql";

constexpr char kPostgresV5[] = R"sql(
ALTER TABLE asset_patch_cache ADD COLUMN bytes BIGINT CHECK (bytes IS NULL OR bytes >= 0);
ALTER TABLE assets ADD COLUMN patch_count BIGINT CHECK (patch_count IS NULL OR patch_count >= 0);
CREATE TABLE asset_cache_use (
  asset_id     TEXT    PRIMARY KEY REFERENCES assets (id),
  last_used_us BIGINT  NOT NULL,
  uses         BIGINT  NOT NULL CHECK (uses >= 0)
);
CREATE INDEX asset_cache_use_by_time ON asset_cache_use (last_used_us);
)sql";

constexpr Migration kMigrations[] = {
    {1, kSchemaV1, kPostgresV1}, {2, kSchemaV2, kPostgresV2}, {3, kSchemaV3, kPostgresV3},
    {4, kSchemaV4, kPostgresV4}, {5, kSchemaV5, kPostgresV5},
};

}  // namespace

std::span<const Migration> EscrowMigrations() { return kMigrations; }
int EscrowSchemaVersion() { return kMigrations[std::size(kMigrations) - 1].version; }

Status ApplyMigrations(Database& db, std::span<const Migration> migrations) {
  for (size_t i = 0; i < migrations.size(); ++i) {
    if (migrations[i].version != static_cast<int>(i) + 1) {
      return InvalidArgument("migration #" + std::to_string(i) + " has version " +
                             std::to_string(migrations[i].version) + ", expected " +
                             std::to_string(i + 1));
    }
  }
  const int latest = static_cast<int>(migrations.size());
  PM_ASSIGN_OR_RETURN(int64_t initial, db.SchemaVersion());
  if (initial > latest) {
    return FailedPrecondition("database schema version " + std::to_string(initial) +
                              " is newer than this binary's " + std::to_string(latest));
  }
  if (initial == latest) return Status::Ok();
  for (const Migration& m : migrations) {
    // Re-read the version inside each write transaction: another process may
    // have migrated the file between our check and our lock.
    PM_ASSIGN_OR_RETURN(Transaction tx, Transaction::Begin(db, Transaction::Mode::kImmediate));
    PM_ASSIGN_OR_RETURN(int64_t current, db.SchemaVersion());
    if (current > latest) {
      return FailedPrecondition("database schema version " + std::to_string(current) +
                                " is newer than this binary's " + std::to_string(latest));
    }
    if (current >= m.version) continue;  // tx rolls back (nothing done)
    const char* sql =
        db.backend() == Backend::kPostgres && m.postgres != nullptr ? m.postgres : m.sql;
    PM_RETURN_IF_ERROR(db.Exec(sql).WithContext("migration " + std::to_string(m.version)));
    PM_RETURN_IF_ERROR(db.SetSchemaVersion(m.version));
    PM_RETURN_IF_ERROR(tx.Commit());
  }
  return Status::Ok();
}

}  // namespace pointmark::storage
