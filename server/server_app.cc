#include "server/server_app.h"

#include <fcntl.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <pthread.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>

#include "core/io/cloud_io.h"
#include "grpc/health/v1/health.pb.h"
#include "server/admin_services.h"
#include "server/authenticator.h"
#include "server/call_drain.h"
#include "server/embed_service.h"
#include "server/grpc_services.h"
#include "server/heap_release.h"
#include "server/identify_service.h"
#include "server/periodic_task.h"
#include "server/roles.h"
#include "server/trace_service.h"
#include "server/verify_service.h"
#include "server/work_limiter.h"
#include "storage/escrow.h"
#include "storage/escrow_copy.h"
#include "storage/file_system.h"

namespace pointmark::server {
namespace {

// gRPC's per-message receive limit. Clients send ~1 MiB chunks; a little
// headroom lets them use up to 4 MiB.
constexpr int kMaxMessageBytes = 8 << 20;

// After the last call in flight returns, how long its trailers and last
// chunks get to reach the client before the connections close.
constexpr std::chrono::milliseconds kSettleAfterDrain{500};

// The master key by the policy of docs/api.md ("Running it"); `from_env` tells
// whether it came from POINTMARK_MASTER_KEY (which is then wiped and unset).
Result<storage::MasterKey> LoadMasterKey(const ServerConfig& config, bool create,
                                         bool* from_env = nullptr) {
  storage::MasterKeyOptions options;
  const char* env = std::getenv("POINTMARK_MASTER_KEY");
  const bool use_env = config.master_key_file.empty() && env != nullptr && *env != '\0';
  if (from_env != nullptr) *from_env = use_env;
  if (!use_env) {
    options.file = config.MasterKeyPath();
    if (config.InsideDataDir(options.file) && !config.allow_master_key_in_data_dir) {
      return FailedPrecondition(
          "master key file " + options.file + " is inside the data dir " + config.data_dir +
          ": every copy of the data dir would carry the key that unseals it; keep it elsewhere "
          "(--master-key-file, POINTMARK_MASTER_KEY) or pass --allow-master-key-in-data-dir");
    }
    storage::FileSystem* fs = storage::FileSystem::Default();
    const std::string legacy = config.data_dir + "/master.key";
    if (config.master_key_file.empty() && !fs->Stat(options.file).ok() && fs->Stat(legacy).ok()) {
      return FailedPrecondition("no master key at " + options.file + ", but " + legacy +
                                " exists, inside the data dir (the old default): move it there "
                                "(mv " +
                                legacy + " " + options.file + "), or pass --master-key-file " +
                                legacy + " --allow-master-key-in-data-dir");
    }
  }
  options.create_if_missing = create;
  return storage::MasterKey::Load(options);
}

Result<std::string> ReadPem(const std::string& path, std::string_view what) {
  Result<std::string> text = ReadFileToString(path);
  if (!text.ok()) return text.status().WithContext(std::string(what));
  return text;
}

Result<std::shared_ptr<grpc::ServerCredentials>> MakeCredentials(const ServerConfig& config) {
  if (!config.tls()) return grpc::InsecureServerCredentials();
  grpc::SslServerCredentialsOptions ssl(
      config.tls_client_ca.empty() ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                   : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  PM_ASSIGN_OR_RETURN(pair.private_key, ReadPem(config.tls_key, "tls_key"));
  PM_ASSIGN_OR_RETURN(pair.cert_chain, ReadPem(config.tls_cert, "tls_cert"));
  ssl.pem_key_cert_pairs.push_back(std::move(pair));
  if (!config.tls_client_ca.empty()) {
    PM_ASSIGN_OR_RETURN(ssl.pem_root_certs, ReadPem(config.tls_client_ca, "tls_client_ca"));
  }
  return grpc::SslServerCredentials(ssl);
}

// The write end of the shutdown pipe while ShutdownSignals is installed, else -1.
std::atomic<int> g_shutdown_pipe{-1};

extern "C" void ForwardShutdownSignal(int sig) {
  const int saved_errno = errno;
  const int fd = g_shutdown_pipe.load();
  const unsigned char byte = static_cast<unsigned char>(sig);
  if (fd >= 0) (void)!write(fd, &byte, 1);  // non-blocking: a full pipe drops repeats
  errno = saved_errno;
}

// SIGTERM and SIGINT, delivered as bytes on a pipe that Wait() reads.
//
// sigwait() alone is not enough: a process-directed signal goes to any thread
// that does not block it, and libraries may start threads of their own (the
// threaded OpenBLAS starts its pool when opened) that never saw our mask; a signal
// landing there would kill the process with no drain. So a handler, which runs
// on whichever thread takes the signal, forwards it to the pipe. Our own
// threads still block the signals (they inherit the mask set here), so the
// handler runs on the waiter, which unblocks them, or on a foreign thread.
class ShutdownSignals {
 public:
  ShutdownSignals() = default;
  ShutdownSignals(const ShutdownSignals&) = delete;
  ShutdownSignals& operator=(const ShutdownSignals&) = delete;
  ~ShutdownSignals() {
    if (fds_[0] < 0) return;
    sigaction(SIGTERM, &old_term_, nullptr);
    sigaction(SIGINT, &old_int_, nullptr);
    g_shutdown_pipe.store(-1);
    close(fds_[0]);
    close(fds_[1]);
  }

  // Call before any thread starts.
  Status Install() {
    if (pipe2(fds_, O_CLOEXEC) != 0) {
      return Internal(std::string("could not create the shutdown pipe: ") + std::strerror(errno));
    }
    fcntl(fds_[1], F_SETFL, O_NONBLOCK);
    g_shutdown_pipe.store(fds_[1]);
    struct sigaction action = {};
    action.sa_handler = ForwardShutdownSignal;
    sigemptyset(&action.sa_mask);
    action.sa_flags = SA_RESTART;
    sigaction(SIGTERM, &action, &old_term_);
    sigaction(SIGINT, &action, &old_int_);
    pthread_sigmask(SIG_BLOCK, &set(), nullptr);
    return Status::Ok();
  }

  // Blocks until SIGTERM or SIGINT arrives; returns its number. One thread.
  int Wait() {
    pthread_sigmask(SIG_UNBLOCK, &set(), nullptr);
    unsigned char sig = 0;
    while (true) {
      const ssize_t n = read(fds_[0], &sig, 1);
      if (n == 1) return sig;
      if (n < 0 && errno == EINTR) continue;
      return SIGTERM;  // cannot happen while we hold the write end; shut down
    }
  }

 private:
  static const sigset_t& set() {
    static const sigset_t signals = [] {
      sigset_t s;
      sigemptyset(&s);
      sigaddset(&s, SIGTERM);
      sigaddset(&s, SIGINT);
      return s;
    }();
    return signals;
  }

  int fds_[2] = {-1, -1};
  struct sigaction old_term_ = {};
  struct sigaction old_int_ = {};
};

storage::EscrowOptions EscrowOptionsFor(const ServerConfig& config) {
  storage::EscrowOptions options;
  options.data_dir = config.data_dir;
  options.database = config.database;
  return options;
}

// Where a new admin token goes: stdout (the last line of `out`), or a new
// 0600 file made before the token exists, so a file that cannot be made
// fails the command before anything is created, and removed if the
// transaction fails.
class TokenOutput {
 public:
  static Result<TokenOutput> Open(const std::string& path) {
    TokenOutput output;
    output.path_ = path;
    if (path.empty()) return output;
    Result<std::unique_ptr<storage::WritableFile>> file =
        storage::FileSystem::Default()->NewWritableFile(path);
    if (!file.ok()) {
      return file.status().WithContext("token file (--token-file must name a new file)");
    }
    output.file_ = std::move(file).value();
    return output;
  }
  ~TokenOutput() {
    if (file_ != nullptr) (void)storage::FileSystem::Default()->DeleteFile(path_);
  }
  TokenOutput(TokenOutput&&) = default;
  TokenOutput& operator=(TokenOutput&&) = default;

  // Writes the token (durably, to the file) and the line that says where it is.
  Status Write(const storage::NewToken& token, std::ostream& out) {
    if (file_ == nullptr) {
      out << "admin token id: " << token.info.id
          << " (the token is on the next line; shown once)\n";
      out << token.token << std::endl;
      return Status::Ok();
    }
    Status written = file_->Append(token.token + "\n");
    if (written.ok()) written = file_->Sync();
    if (written.ok()) written = file_->Close();
    if (!written.ok()) {  // the token exists but nobody has it: say how to get another
      return written.WithContext("admin token " + token.info.id +
                                 " was created but could not be written (revoke it; make "
                                 "another with pointmark-server admin-token)");
    }
    file_.reset();
    out << "admin token id: " << token.info.id << " (the token is in " << path_
        << ", mode 0600; read it, then delete the file)" << std::endl;
    return Status::Ok();
  }

 private:
  TokenOutput() = default;
  std::string path_;
  std::unique_ptr<storage::WritableFile> file_;
};

}  // namespace

Status RunInit(const ServerConfig& config, std::ostream& out, const std::string& token_file) {
  if (config.data_dir.empty()) return InvalidArgument("data_dir is required (--data-dir)");
  storage::FileSystem* fs = storage::FileSystem::Default();
  // SQLite: the database file is made after the master key. PostgreSQL: the
  // key file (or POINTMARK_MASTER_KEY) is what an earlier init left.
  const bool resuming = config.database.empty() ? fs->Stat(config.data_dir + "/escrow.db").ok()
                                                : (std::getenv("POINTMARK_MASTER_KEY") != nullptr ||
                                                   fs->Stat(config.MasterKeyPath()).ok());
  PM_ASSIGN_OR_RETURN(TokenOutput token_out, TokenOutput::Open(token_file));
  PM_RETURN_IF_ERROR(fs->CreateDirs(config.data_dir));
  // The master key is created before the database, so a database without its
  // key is not an interrupted init: the key is not created again then.
  bool from_env = false;
  PM_ASSIGN_OR_RETURN(storage::MasterKey master,
                      LoadMasterKey(config, /*create=*/!resuming, &from_env));
  PM_ASSIGN_OR_RETURN(auto escrow, storage::Escrow::Open(EscrowOptionsFor(config), master));
  storage::KeyVersionInfo key;
  storage::NewToken token;
  PM_RETURN_IF_ERROR(escrow->WithTransaction([&](storage::Tx& tx) -> Status {
    // Init's one transaction creates both; either both exist or neither.
    PM_ASSIGN_OR_RETURN(int64_t keys, tx.db().QueryInt64("SELECT COUNT(*) FROM key_versions"));
    PM_ASSIGN_OR_RETURN(int64_t tokens, tx.db().QueryInt64("SELECT COUNT(*) FROM tokens"));
    if (keys > 0 || tokens > 0) {
      return FailedPrecondition("data dir " + config.data_dir +
                                " already holds an initialised escrow; refusing to init again "
                                "(for a lost admin token: pointmark-server admin-token)");
    }
    PM_ASSIGN_OR_RETURN(key, tx.keys().Create("default"));
    PM_RETURN_IF_ERROR(tx.audit().Append({"init", "CreateKey", "default:1", "OK"}).status());
    PM_ASSIGN_OR_RETURN(std::vector<storage::EvidenceKeyInfo> evidence, tx.evidence_keys().List());
    if (evidence.empty()) {  // the claim-signing key (docs/evidence.md)
      PM_ASSIGN_OR_RETURN(storage::EvidenceKeyInfo made, tx.evidence_keys().Rotate());
      PM_RETURN_IF_ERROR(tx.audit()
                             .Append({"init", "CreateEvidenceKey",
                                      "evidence:" + std::to_string(made.version), "OK"})
                             .status());
    }
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create("first admin", storage::Role::kAdmin));
    return tx.audit().Append({"init", "CreateToken", token.info.id, "OK role admin"}).status();
  }));
  out << (resuming ? "resumed an interrupted init of the escrow in " : "initialized escrow in ")
      << config.data_dir << "\n";
  if (from_env) {
    out << "master key: from POINTMARK_MASTER_KEY (keep it; the escrow cannot be opened without "
           "it)\n";
  } else {
    out << "master key file: " << config.MasterKeyPath()
        << " (mode 0600; back it up: the escrow cannot be opened without it)\n";
  }
  out << "key: " << key.name << " version " << key.version << "\n";
  return token_out.Write(token, out);
}

Status RunAdminToken(const ServerConfig& config, const std::string& name, std::ostream& out,
                     const std::string& token_file) {
  if (config.data_dir.empty()) return InvalidArgument("data_dir is required (--data-dir)");
  if (config.database.empty() &&
      !storage::FileSystem::Default()->Stat(config.data_dir + "/escrow.db").ok()) {
    return FailedPrecondition("data dir " + config.data_dir +
                              " holds no escrow (escrow.db); run pointmark-server init");
  }
  PM_ASSIGN_OR_RETURN(TokenOutput token_out, TokenOutput::Open(token_file));
  PM_ASSIGN_OR_RETURN(storage::MasterKey master, LoadMasterKey(config, /*create=*/false));
  PM_ASSIGN_OR_RETURN(auto escrow, storage::Escrow::Open(EscrowOptionsFor(config), master));
  storage::NewToken token;
  PM_RETURN_IF_ERROR(escrow->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create(name, storage::Role::kAdmin));
    return tx.audit()
        .Append({"break-glass", "CreateToken", token.info.id, "OK role admin offline"})
        .status();
  }));
  spdlog::warn("break-glass: created admin token {} ('{}') offline", token.info.id, name);
  return token_out.Write(token, out);
}

Status RunMigrate(const ServerConfig& config, std::ostream& out) {
  if (config.data_dir.empty()) return InvalidArgument("--from-data-dir is required");
  if (config.database.empty()) return InvalidArgument("--database (a PostgreSQL URL) is required");
  if (!storage::FileSystem::Default()->Stat(config.data_dir + "/escrow.db").ok()) {
    return FailedPrecondition("data dir " + config.data_dir +
                              " holds no SQLite escrow (escrow.db)");
  }
  PM_ASSIGN_OR_RETURN(storage::MasterKey master, LoadMasterKey(config, /*create=*/false));
  PM_ASSIGN_OR_RETURN(storage::EscrowCopyReport report,
                      storage::CopyEscrowToPostgres(config.data_dir, config.database, master));
  out << "copied the escrow in " << config.data_dir << " to PostgreSQL:\n";
  for (const auto& [table, rows] : report.rows) out << "  " << table << ": " << rows << " rows\n";
  out << "audit chain: " << report.audit_entries << " entries verified, head "
      << storage::FormatAuditAnchor(report.audit_head) << " (the same as the source's)\n";
  out << "serve it with: pointmark-server serve --data-dir " << config.data_dir
      << " --database URL (the blobs stay in " << config.data_dir
      << "/blobs; escrow.db is no longer read: move it out of the data dir so that no server "
         "opens it without --database)"
      << std::endl;
  return Status::Ok();
}

Status RunServe(const ServerConfig& config) {
  PM_RETURN_IF_ERROR(ValidateServeConfig(config));
  // Before any thread of ours starts, so they all inherit the signal mask.
  ShutdownSignals signals;
  PM_RETURN_IF_ERROR(signals.Install());
  // Also before any thread: glibc sizes its arenas as threads first allocate.
  const int malloc_arenas = config.malloc_arenas > 0 ? LimitMallocArenas(config.malloc_arenas) : 0;

  PM_ASSIGN_OR_RETURN(storage::MasterKey master, LoadMasterKey(config, /*create=*/false));
  const storage::EscrowOptions escrow_options = EscrowOptionsFor(config);
  PM_ASSIGN_OR_RETURN(auto escrow, storage::Escrow::Open(escrow_options, master));
  // An escrow initialised before claims were signed gets its evidence key now.
  PM_ASSIGN_OR_RETURN(bool made_evidence_key, escrow->EnsureEvidenceKey("serve"));
  if (made_evidence_key) spdlog::info("created evidence key version 1 (claims are signed)");

  ServiceOptions options;
  options.max_points = config.max_points;
  options.core_threads = config.core_threads;
  options.basis_cache_budget_bytes = config.basis_cache_budget_bytes;
  options.allow_paper_prng = config.allow_paper_prng;
  WorkLimiter workers(config.effective_workers(), ReleaseFreedHeap);
  WorkLimiter stream_gate(config.max_streams);
  CallDrain drain;
  Authenticator authenticator(escrow.get());
  EmbedService embed(escrow.get(), &workers, options);
  VerifyService verify(escrow.get(), &workers, options);
  AssetIndexOptions index_options = IdentifyService::DefaultIndexOptions(options);
  index_options.time_budget_seconds = config.identify_budget_seconds;
  PM_ASSIGN_OR_RETURN(
      std::unique_ptr<IdentifyService> identify,
      IdentifyService::Create(escrow.get(), &workers, &verify, options, std::move(index_options)));
  TraceService trace(escrow.get(), &workers, &verify, options);
  AssetAdmin assets(escrow.get(), options);
  KeyAdmin keys(escrow.get());
  TokenAdmin tokens(escrow.get());
  ClaimAdmin claims(escrow.get(), options);
  MaintenanceAdmin maintenance(escrow.get(), escrow_options.gc_grace_us);
  // Declared before the handlers so that it outlives them; flushed once a
  // window (below) and on destruction.
  RefusalAuditor refusals(escrow.get());
  MemoryBudget upload_budget(config.upload_budget_bytes);
  CallWatchdog watchdog({.upload_idle = std::chrono::seconds(config.upload_idle_seconds),
                         .max_call = std::chrono::seconds(config.max_call_seconds)});
  HandlerDeps deps{.escrow = escrow.get(),
                   .authenticator = &authenticator,
                   .embed = &embed,
                   .verify = &verify,
                   .identify = identify.get(),
                   .trace = &trace,
                   .assets = &assets,
                   .keys = &keys,
                   .tokens = &tokens,
                   .claims = &claims,
                   .maintenance = &maintenance,
                   .refusals = &refusals,
                   .stream_gate = &stream_gate,
                   .upload_budget = &upload_budget,
                   .watchdog = &watchdog,
                   .drain = &drain,
                   .max_upload_bytes = config.max_upload_bytes};
  WatermarkHandler watermark_handler(deps);
  AssetHandler asset_handler(deps);
  KeyHandler key_handler(deps);
  ClaimHandler claim_handler(deps);
  TokenHandler token_handler(deps);
  MaintenanceHandler maintenance_handler(deps);

  PM_ASSIGN_OR_RETURN(auto credentials, MakeCredentials(config));
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  // gRPC's default health service is built on its own copy of health.proto,
  // outside Protobuf's descriptor pool, so reflection would list the service
  // but could not describe it. Touching our generated copy links it in.
  (void)grpc::health::v1::HealthCheckResponse::descriptor();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(config.listen, credentials, &port);
  builder.SetMaxReceiveMessageSize(kMaxMessageBytes);
  // Dead peers are found by keepalive pings, and no connection lives forever,
  // so load balancers can rebalance and half-open connections do not pile up.
  const auto ms = [](int seconds) { return seconds * 1000; };
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, ms(config.keepalive_seconds));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, ms(config.keepalive_timeout_seconds));
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS,
                             ms(config.max_connection_idle_seconds));
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, ms(config.max_connection_age_seconds));
  builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS,
                             ms(config.max_connection_age_grace_seconds));
  builder.RegisterService(&watermark_handler);
  builder.RegisterService(&asset_handler);
  builder.RegisterService(&key_handler);
  builder.RegisterService(&claim_handler);
  builder.RegisterService(&token_handler);
  builder.RegisterService(&maintenance_handler);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    return Unavailable("could not listen on " + config.listen);
  }
  // The audit head, for anchors kept outside the escrow (docs/storage.md).
  auto log_audit_head = [&escrow] {
    Result<storage::AuditHead> head = escrow->AuditHeadNow();
    if (head.ok()) {
      spdlog::info("audit head {}", storage::FormatAuditAnchor(*head));
    } else {
      spdlog::error("audit head unreadable: {}", head.status().ToString());
    }
  };
  log_audit_head();  // before SERVING: the first line is there when clients come
  // Each service by name too, so probes that ask for one (`pointmark health
  // --service`, grpc_health_probe -service) get an answer; the drain below
  // turns them all NOT_SERVING at once.
  for (const RpcInfo& rpc : RpcTable()) {
    const std::string_view method = rpc.full_method.substr(1);  // "pointmark.v1.X/Y"
    server->GetHealthCheckService()->SetServingStatus(
        std::string(method.substr(0, method.find('/'))), true);
  }
  server->GetHealthCheckService()->SetServingStatus(true);
  std::string host = config.listen.substr(0, config.listen.rfind(':'));
  std::string transport = config.tls() ? (config.tls_client_ca.empty() ? "TLS" : "mTLS")
                          : IsLoopbackHost(config.listen)
                              ? "plaintext, loopback only"
                              : "PLAINTEXT on a non-loopback address (--allow-insecure-remote)";
  spdlog::info(
      "listening on {}:{} ({}); workers={} max_streams={} max_upload_bytes={} "
      "upload_budget_bytes={} max_points={} malloc_arenas={} gc_interval_seconds={} data_dir={}",
      host, port, transport, workers.slots(), stream_gate.slots(), config.max_upload_bytes,
      config.upload_budget_bytes, config.max_points,
      malloc_arenas > 0 ? std::to_string(malloc_arenas) : std::string("glibc default"),
      config.gc_interval_seconds, config.data_dir);
  if (!config.tls() && !IsLoopbackHost(config.listen)) {
    spdlog::warn("TLS is off and the address is not loopback: tokens travel in clear text");
  }

  PeriodicTask refusal_flush(RefusalAuditOptions{}.window, [&refusals] { refusals.Flush(); });
  std::unique_ptr<PeriodicTask> head_schedule;
  if (config.audit_head_log_seconds > 0) {
    head_schedule = std::make_unique<PeriodicTask>(
        std::chrono::seconds(config.audit_head_log_seconds), log_audit_head);
  }

  // Periodic blob GC; it starts no run once shutdown begins, and a run in
  // progress is waited for after the drain.
  std::unique_ptr<PeriodicTask> gc_schedule;
  if (config.gc_interval_seconds > 0) {
    gc_schedule = std::make_unique<PeriodicTask>(
        std::chrono::seconds(config.gc_interval_seconds),
        [&maintenance] { (void)maintenance.CollectGarbageScheduled(); });  // logs its outcome
  }

  std::thread waiter([&] {
    const int received = signals.Wait();
    if (gc_schedule != nullptr) gc_schedule->RequestStop();
    if (head_schedule != nullptr) head_schedule->RequestStop();
    spdlog::info("received signal {}: health NOT_SERVING, draining for up to {} s", received,
                 config.shutdown_grace_seconds);
    server->GetHealthCheckService()->SetServingStatus(false);
    // Finish the calls in flight while their connections stay open (see
    // call_drain.h), give their last bytes a moment to reach the clients,
    // then close what is left.
    const auto grace = std::chrono::seconds(config.shutdown_grace_seconds);
    const auto drain_deadline = std::chrono::steady_clock::now() + grace;
    drain.StartDrain();
    if (drain.WaitForIdle(drain_deadline)) {
      std::this_thread::sleep_until(
          std::min(drain_deadline, std::chrono::steady_clock::now() + kSettleAfterDrain));
    } else {
      spdlog::warn("{} call(s) still running after {} s; cancelling them", drain.in_flight(),
                   config.shutdown_grace_seconds);
    }
    server->Shutdown(std::chrono::system_clock::now() +
                     std::max(std::chrono::steady_clock::duration::zero(),
                              drain_deadline - std::chrono::steady_clock::now()));
  });
  server->Wait();
  waiter.join();
  gc_schedule.reset();
  head_schedule.reset();
  workers.Close();
  stream_gate.Close();
  spdlog::info("shut down cleanly");
  return Status::Ok();
}

}  // namespace pointmark::server
