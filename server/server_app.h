// The two commands of pointmark-server: init (create an escrow) and serve.
#pragma once

#include <ostream>
#include <string>

#include "base/status.h"
#include "server/config.h"

namespace pointmark::server {

// Creates the escrow in config.data_dir: the database, the master key (a new
// 0600 file at MasterKeyPath() unless master_key_file names an existing one,
// or POINTMARK_MASTER_KEY is set and no file is named), the key "default" and
// a first admin token. Writes a short summary to `out`, the token alone on the
// last line, or, when `token_file` is given, to that new file (mode 0600; it
// must not exist, and is made before anything else). An init interrupted after the database was
// created (no key, no token yet) is resumed; kFailedPrecondition if the data directory already
// holds an initialised escrow.
Status RunInit(const ServerConfig& config, std::ostream& out, const std::string& token_file = "");

// Break-glass for a lost admin token: opens the escrow offline (the server
// must be stopped: the data dir is locked while it runs) with the master key,
// creates an admin token named `name`, audits it as caller "break-glass", and
// writes the token alone on the last line of `out` (or to `token_file`, as
// RunInit does).
Status RunAdminToken(const ServerConfig& config, const std::string& name, std::ostream& out,
                     const std::string& token_file = "");

// Copies the SQLite escrow in config.data_dir into the empty PostgreSQL
// database config.database (storage/escrow_copy.h): every row, checked by
// row counts and by the audit chain, which must verify with the same head.
// The server must be stopped (the data dir is locked meanwhile). Writes what
// it copied and how to serve the copy to `out`.
Status RunMigrate(const ServerConfig& config, std::ostream& out);

// Opens the escrow and serves until SIGTERM or SIGINT, then shuts down
// gracefully: health NOT_SERVING, no new calls, in-flight calls get
// shutdown_grace_seconds, the rest are cancelled. OK after a clean shutdown.
Status RunServe(const ServerConfig& config);

}  // namespace pointmark::server
