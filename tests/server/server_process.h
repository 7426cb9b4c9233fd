// Runs the real pointmark-server binary for integration tests: `init` in a
// temp data dir (admin token from the last stdout line), `serve` on a free
// loopback port (port 0; the bound port is read from the log), health wait,
// SIGTERM stop. Also a bearer-token helper for stubs.
#pragma once

#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "pointmark/v1/common.pb.h"

extern char** environ;

namespace pointmark::server::testing {

// A channel with no call in flight has no thread reading its socket; gRPC's
// backup poller reads it every 5 s. So a server stopping with the test's idle
// channel still open waited up to 5 s for the ping answering its GOAWAY
// (every test that stopped a server took 5.2 s; now about 1). Set before
// main, so before gRPC initialises; an explicit value in the environment wins.
inline const bool kFastBackupPoll =
    setenv("GRPC_CLIENT_CHANNEL_BACKUP_POLL_INTERVAL_MS", "50", /*overwrite=*/0) == 0;

// Runs `command` through the shell; returns its exit code and stdout.
inline int RunCommand(const std::string& command, std::string* out) {
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buf[4096];
  size_t n;
  out->clear();
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) out->append(buf, n);
  int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

inline std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class ServerProcess {
 public:
  explicit ServerProcess(std::string data_dir) : data_dir_(std::move(data_dir)) {}
  ~ServerProcess() { Stop(); }

  // `pointmark-server init` with `extra` flags; returns the admin token
  // (empty on failure).
  std::string Init(const std::vector<std::string>& extra = {}) {
    std::string command = std::string(POINTMARK_SERVER_BIN) + " init --data-dir " + data_dir_;
    for (const std::string& e : extra) command += " '" + e + "'";
    std::string out;
    int rc = RunCommand(command + " 2>/dev/null", &out);
    EXPECT_EQ(rc, 0) << out;
    return LastLine(out);
  }

  // `pointmark-server serve` with `extra` flags; waits for health SERVING.
  // `credentials` is what the test's channel uses (TLS servers need TLS).
  bool Start(
      const std::vector<std::string>& extra = {},
      std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials()) {
    // Several servers may share one data dir (replicas on one PostgreSQL).
    static std::atomic<int> instances{0};
    if (instance_ == 0) instance_ = ++instances;
    log_path_ = data_dir_ + "/server-" + (instance_ > 1 ? std::to_string(instance_) + "-" : "") +
                std::to_string(++starts_) + ".log";
    std::vector<std::string> args = {
        POINTMARK_SERVER_BIN, "serve",     "--data-dir", data_dir_,        "--listen",
        "127.0.0.1:0",        "--workers", "2",          "--core-threads", "2"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0600);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    int rc = posix_spawn(&pid_, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) return false;

    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    const std::string marker = "listening on 127.0.0.1:";
    while (std::chrono::steady_clock::now() < until) {
      std::string log = Log();
      size_t at = log.find(marker);
      if (at != std::string::npos) {
        port_ = std::atoi(log.c_str() + at + marker.size());
        break;
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        ADD_FAILURE() << "server exited early:\n" << Log();
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (port_ == 0) return false;
    channel_ = grpc::CreateChannel(address(), credentials);
    return WaitHealth(grpc::health::v1::HealthCheckResponse::SERVING, std::chrono::seconds(30));
  }

  pid_t pid() const { return pid_; }

  // Health status of `service` ("": the server) without a token; UNKNOWN if
  // the call fails.
  grpc::health::v1::HealthCheckResponse::ServingStatus Health(const std::string& service = "") {
    auto stub = grpc::health::v1::Health::NewStub(channel_);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    grpc::health::v1::HealthCheckRequest req;
    req.set_service(service);
    grpc::health::v1::HealthCheckResponse resp;
    if (!stub->Check(&ctx, req, &resp).ok()) return grpc::health::v1::HealthCheckResponse::UNKNOWN;
    return resp.status();
  }

  bool WaitHealth(grpc::health::v1::HealthCheckResponse::ServingStatus want,
                  std::chrono::seconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (Health() == want) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return false;
  }

  // SIGTERM and wait; returns the exit code (-1 if it did not exit normally).
  int Stop() {
    if (pid_ <= 0) return last_exit_;
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    port_ = 0;
    last_exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return last_exit_;
  }

  void Signal(int sig) {
    if (pid_ > 0) kill(pid_, sig);
  }
  int Wait() {
    int status = 0;
    if (pid_ > 0) waitpid(pid_, &status, 0);
    pid_ = -1;
    last_exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return last_exit_;
  }

  std::string Log() const { return ReadWholeFile(log_path_); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }
  std::shared_ptr<grpc::Channel> channel() const { return channel_; }
  const std::string& data_dir() const { return data_dir_; }

 private:
  std::string data_dir_;
  std::string log_path_;
  pid_t pid_ = -1;
  int port_ = 0;
  int starts_ = 0;
  int instance_ = 0;
  int last_exit_ = -1;
  std::shared_ptr<grpc::Channel> channel_;
};

// Parameters small enough for the few-thousand-point test clouds, as sent
// on the wire (w = 16, c = 3, u = 10; the rest the server's defaults).
inline ::pointmark::v1::WatermarkParams SmallWireParams() {
  ::pointmark::v1::WatermarkParams p;
  p.set_bits(16);
  p.set_chip_rate(3);
  p.set_freq_usage(10);
  return p;
}

// A ClientContext carrying `token` (none when empty) and a deadline.
inline std::unique_ptr<grpc::ClientContext> Context(const std::string& token,
                                                    int deadline_seconds = 120) {
  auto ctx = std::make_unique<grpc::ClientContext>();
  if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(deadline_seconds));
  return ctx;
}

}  // namespace pointmark::server::testing
