// A real PostgreSQL server for tests, started by the test itself: initdb and
// pg_ctl in a temporary directory, listening on a free loopback port, stopped
// (immediate shutdown) and removed when the object is destroyed.
//
//   PM_ASSERT_OK_AND_ASSIGN(auto pg, PostgresServer::Start());
//   PM_ASSERT_OK_AND_ASSIGN(std::string url, pg->CreateDatabase("escrow_a"));
//   EscrowOptions options{.data_dir = dir, .database = url};
//
// The binaries are Debian's (/usr/lib/postgresql/<major>/bin, package
// postgresql), or $POINTMARK_PG_BIN. PostgreSQL refuses to run as root, so
// as root the server runs as the `postgres` user (runuser). Authentication is
// trust on loopback; fsync is off (tests do not survive power loss).
//
// Test-only: in pointmark_storage_testing. Thread-safe after Start.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "base/status.h"

namespace pointmark::storage::testing {

class PostgresServer {
 public:
  static Result<std::unique_ptr<PostgresServer>> Start();
  // One server per test process, started at first use and stopped at exit.
  static Result<PostgresServer*> Shared();
  ~PostgresServer();

  // Stops the server (fast shutdown: connections are closed) and starts it
  // again on the same port and data.
  Status Restart();
  // A new, empty UTF8 database; returns its URL.
  Result<std::string> CreateDatabase(const std::string& name);
  // A database name unique in this process ("<prefix>_<n>").
  std::string UniqueName(const std::string& prefix);
  int port() const { return port_; }
  const std::string& dir() const { return dir_; }
  std::string Url(const std::string& database) const;

 private:
  PostgresServer() = default;
  Status Run(const std::string& command) const;  // as the server's user
  Status StartServer();                          // pg_ctl start on port_
  std::string bin_;
  std::string dir_;
  std::string run_as_;  // "runuser -u postgres -- " as root, else empty
  int port_ = 0;
  bool started_ = false;
  std::mutex mu_;
  int next_name_ = 0;
};

}  // namespace pointmark::storage::testing
