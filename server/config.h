// Server configuration: flags > environment (POINTMARK_*) > JSON config file >
// defaults, resolved per setting.
//
// Every setting has one name in three spellings: the flag "--max-upload-bytes",
// the environment variable "POINTMARK_MAX_UPLOAD_BYTES" and the config-file key
// "max_upload_bytes" (a JSON object; values may be strings, numbers or
// booleans). docs/api.md lists them all.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"

namespace pointmark::server {

struct ServerConfig {
  // Escrow directory (database, blobs). Required.
  std::string data_dir;
  // Default empty: the escrow's rows are in DATA_DIR/escrow.db (SQLite). A
  // PostgreSQL URL (postgresql://user@host:port/db): the rows are there, and
  // DATA_DIR holds the blobs only, shared by every server on that database
  // (docs/storage.md, "Two backends").
  std::string database;
  // Master key file. Default empty: POINTMARK_MASTER_KEY (64 hex chars) if set,
  // else <data_dir>.master.key, beside the data dir and not in it, so that a
  // copy of the data dir does not carry the key that unseals it.
  std::string master_key_file;
  // Accept a master key file inside data_dir. Default false: refused, since
  // every backup of the data dir would then hold the key too.
  bool allow_master_key_in_data_dir = false;
  // Let Embed use the paper's weak PRNG (ServiceOptions::allow_paper_prng).
  // Default false.
  bool allow_paper_prng = false;
  // HOST:PORT to listen on. Default "127.0.0.1:50051".
  std::string listen = "127.0.0.1:50051";
  // PEM files. TLS is on when cert and key are both set; a client CA turns on
  // mTLS (clients must present a certificate it signed). Default: all empty.
  std::string tls_cert;
  std::string tls_key;
  std::string tls_client_ca;
  // Without TLS the server refuses a non-loopback listen address unless this is
  // set. Default false.
  bool allow_insecure_remote = false;
  // Largest Embed/Verify upload, bytes. Default 256 MiB.
  uint64_t max_upload_bytes = 256ull << 20;
  // Bytes all upload buffers may hold together (server/memory_budget.h);
  // at least max_upload_bytes. Default 1 GiB: four largest uploads.
  uint64_t upload_budget_bytes = 1ull << 30;
  // An upload stream with no message for this long is cancelled. Default 60.
  int upload_idle_seconds = 60;
  // An Embed/Verify/Identify call running this long is cancelled, whatever
  // deadline its client set. Default 3600.
  int max_call_seconds = 3600;
  // Connections (docs/api.md, "Connections"). An HTTP/2 ping goes to a peer
  // with calls open after keepalive_seconds without traffic, and a peer that
  // does not answer within keepalive_timeout_seconds is closed, with its calls
  // and their upload reservations. A connection idle (no calls) for
  // max_connection_idle_seconds, or older than max_connection_age_seconds, is
  // sent GOAWAY; its calls then get max_connection_age_grace_seconds to end.
  // Defaults 60, 20, 900, 3600, 600.
  int keepalive_seconds = 60;
  int keepalive_timeout_seconds = 20;
  int max_connection_idle_seconds = 900;
  int max_connection_age_seconds = 3600;
  int max_connection_age_grace_seconds = 600;
  // Largest cloud, points. Default 5,000,000.
  int64_t max_points = 5'000'000;
  // Heavy steps (parse + core + serialize) running at once; others queue.
  // Default 0 = number of cores.
  int workers = 0;
  // Threads each core Embed/Verify call may use. Default 0 = number of cores.
  int core_threads = 0;
  // ServiceOptions::basis_cache_budget_bytes. Default -1 (no limit).
  int64_t basis_cache_budget_bytes = -1;
  // glibc malloc arenas (server/heap_release.h); MALLOC_ARENA_MAX in the
  // environment wins; 0 keeps glibc's default (8 x cores). Default 2.
  int malloc_arenas = 2;
  // Embed/Verify streams open at once (uploads held in memory); one more is
  // refused with RESOURCE_EXHAUSTED. Default 32.
  int max_streams = 32;
  // On SIGTERM/SIGINT, in-flight calls get this long to finish. Default 30.
  int shutdown_grace_seconds = 30;
  // Wall-time budget of Identify's shape ranking, seconds (the candidates'
  // registrations have their own). Default 2.
  int identify_budget_seconds = 2;
  // Blob garbage collection runs every this many seconds, the first one
  // interval after start; 0 turns it off (the CollectGarbage RPC still works).
  // Default 3600.
  int gc_interval_seconds = 3600;
  // The audit log's head (seq:hash) is logged at start and every N seconds, so
  // that log shipping keeps anchors outside the escrow; 0 logs it at start
  // only. Default 3600.
  int audit_head_log_seconds = 3600;
  // spdlog level: trace, debug, info, warn, error. Default "info".
  std::string log_level = "info";

  // Whether TLS is configured.
  bool tls() const { return !tls_cert.empty(); }
  // `workers` with 0 resolved to the number of cores.
  int effective_workers() const;
  // The master key file to use when one is needed (see master_key_file).
  std::string MasterKeyPath() const;
  // Whether `path` lies inside data_dir (after resolving "..", symlinks of
  // the existing part, and trailing slashes).
  bool InsideDataDir(const std::string& path) const;
};

// The settings, for flag registration and docs: key ("max_upload_bytes"),
// whether it is a boolean flag, and its help text.
struct SettingInfo {
  std::string key;
  bool boolean = false;
  std::string help;
};
const std::vector<SettingInfo>& Settings();

std::string FlagName(const std::string& key);  // "max_upload_bytes" -> "--max-upload-bytes"
std::string EnvName(const std::string& key);   // -> "POINTMARK_MAX_UPLOAD_BYTES"

// Values given on the command line, by key ("true" for a given boolean flag).
using FlagValues = std::map<std::string, std::string>;
// Returns the environment variable's value, or nullopt if unset.
using EnvLookup = std::function<std::optional<std::string>(const std::string& name)>;
EnvLookup ProcessEnv();

// Resolves every setting with the precedence flags > env > file > default.
// `config_file_text` is the JSON text of the config file, if one is used.
// kInvalidArgument names the setting and the source of a bad value
// ("max_points from POINTMARK_MAX_POINTS: expected an integer, got 'x'"), an
// unknown file key, or malformed JSON.
Result<ServerConfig> ResolveConfig(const FlagValues& flags, const EnvLookup& env,
                                   const std::optional<std::string>& config_file_text);

// Checks a resolved config for `serve`: data_dir set, listen is HOST:PORT,
// TLS files paired, limits positive, and a non-loopback address only with TLS
// or allow_insecure_remote (kFailedPrecondition, saying which flag to pass).
Status ValidateServeConfig(const ServerConfig& config);

// True for 127.0.0.0/8, localhost and [::1].
bool IsLoopbackHost(const std::string& host_port);

}  // namespace pointmark::server
