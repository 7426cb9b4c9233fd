#include "storage/testing/postgres_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <pwd.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "storage/database.h"

namespace pointmark::storage::testing {
namespace {

Result<std::string> FindBinaries() {
  if (const char* env = std::getenv("POINTMARK_PG_BIN"); env != nullptr && *env != '\0') {
    return std::string(env);
  }
  std::error_code ec;
  std::string best;
  int best_major = -1;
  for (const auto& entry : std::filesystem::directory_iterator("/usr/lib/postgresql", ec)) {
    const std::string bin = entry.path().string() + "/bin";
    if (!std::filesystem::exists(bin + "/initdb", ec)) continue;
    const int major = std::atoi(entry.path().filename().c_str());
    if (major > best_major) {
      best_major = major;
      best = bin;
    }
  }
  if (best.empty()) {
    return FailedPrecondition(
        "no PostgreSQL server binaries under /usr/lib/postgresql/*/bin (install Debian's "
        "postgresql package: scripts/install-deps.sh) and POINTMARK_PG_BIN is not set");
  }
  return best;
}

Result<int> FreeLoopbackPort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return Internal("socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    ::close(fd);
    return Internal("could not find a free loopback port");
  }
  const int port = ntohs(addr.sin_port);
  ::close(fd);
  return port;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

}  // namespace

Status PostgresServer::Run(const std::string& command) const {
  const std::string full = run_as_ + command + " >>" + dir_ + "/commands.log 2>&1";
  const int rc = std::system(full.c_str());
  if (rc != 0) {
    std::string log = ReadFile(dir_ + "/commands.log");
    if (log.size() > 2000) log = log.substr(log.size() - 2000);
    return Internal("'" + command + "' failed (" + std::to_string(rc) + "): " + log);
  }
  return Status::Ok();
}

Result<std::unique_ptr<PostgresServer>> PostgresServer::Start() {
  std::unique_ptr<PostgresServer> pg(new PostgresServer());
  PM_ASSIGN_OR_RETURN(pg->bin_, FindBinaries());
  const char* base = std::getenv("TMPDIR");
  std::string tmpl = std::string(base != nullptr ? base : "/tmp") + "/pm_postgres_XXXXXX";
  if (::mkdtemp(tmpl.data()) == nullptr) return Internal("mkdtemp failed for " + tmpl);
  pg->dir_ = tmpl;
  if (::geteuid() == 0) {
    const passwd* user = ::getpwnam("postgres");
    if (user == nullptr) {
      return FailedPrecondition(
          "running as root and there is no 'postgres' user to run the "
          "PostgreSQL server as");
    }
    if (::chown(pg->dir_.c_str(), user->pw_uid, user->pw_gid) != 0) {
      return Internal("cannot chown " + pg->dir_ + " to postgres");
    }
    pg->run_as_ = "runuser -u postgres -- ";
  }
  // The log must be writable by the server's user.
  {
    std::ofstream(pg->dir_ + "/commands.log").flush();
    if (!pg->run_as_.empty()) {
      const passwd* user = ::getpwnam("postgres");
      (void)::chown((pg->dir_ + "/commands.log").c_str(), user->pw_uid, user->pw_gid);
    }
  }
  PM_RETURN_IF_ERROR(pg->Run(pg->bin_ + "/initdb -D " + pg->dir_ +
                             "/data -U pointmark --auth=trust -E UTF8 --locale=C.UTF-8 --no-sync"));
  // Three tries: another process may take the port between our probe and the bind.
  Status started;
  for (int attempt = 0; attempt < 3; ++attempt) {
    PM_ASSIGN_OR_RETURN(pg->port_, FreeLoopbackPort());
    started = pg->StartServer();
    if (started.ok()) break;
  }
  PM_RETURN_IF_ERROR(started);
  pg->started_ = true;
  return pg;
}

Status PostgresServer::StartServer() {
  const std::string options = "-c listen_addresses=127.0.0.1 -p " + std::to_string(port_) + " -k " +
                              dir_ + " -c fsync=off -c max_connections=200";
  Status s = Run(bin_ + "/pg_ctl -D " + dir_ + "/data -l " + dir_ + "/server.log -w -t 60 -o '" +
                 options + "' start");
  if (!s.ok()) {
    return s.WithContext("PostgreSQL did not start; server.log: " +
                         ReadFile(dir_ + "/server.log").substr(0, 2000));
  }
  return s;
}

Status PostgresServer::Restart() {
  PM_RETURN_IF_ERROR(Run(bin_ + "/pg_ctl -D " + dir_ + "/data -m fast -w stop"));
  return StartServer();
}

Result<PostgresServer*> PostgresServer::Shared() {
  static std::mutex mu;
  static std::unique_ptr<PostgresServer> shared;
  static Status failed;
  std::lock_guard<std::mutex> lock(mu);
  if (shared != nullptr) return shared.get();
  if (!failed.ok()) return failed;
  Result<std::unique_ptr<PostgresServer>> started = Start();
  if (!started.ok()) {
    failed = started.status();
    return failed;
  }
  shared = std::move(*started);
  return shared.get();
}

PostgresServer::~PostgresServer() {
  if (started_) {
    (void)Run(bin_ + "/pg_ctl -D " + dir_ + "/data -m immediate -w stop");
  }
  std::error_code ec;
  if (!dir_.empty()) std::filesystem::remove_all(dir_, ec);
}

std::string PostgresServer::Url(const std::string& database) const {
  return "postgresql://pointmark@127.0.0.1:" + std::to_string(port_) + "/" + database;
}

std::string PostgresServer::UniqueName(const std::string& prefix) {
  std::lock_guard<std::mutex> lock(mu_);
  return prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(next_name_++);
}

Result<std::string> PostgresServer::CreateDatabase(const std::string& name) {
  PM_ASSIGN_OR_RETURN(Database admin, Database::OpenPostgres(Url("postgres")));
  PM_RETURN_IF_ERROR(admin.Exec("CREATE DATABASE \"" + name + "\" ENCODING 'UTF8'"));
  return Url(name);
}

}  // namespace pointmark::storage::testing
