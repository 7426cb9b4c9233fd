#include "server/config.h"

#include <nlohmann/json.hpp>

#include <cctype>
#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "base/cpu_count.h"

namespace pointmark::server {
namespace {

using Setter = Status (*)(ServerConfig&, const std::string&);

Result<int64_t> ParseInt(const std::string& text, int64_t min) {
  int64_t v = 0;
  auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size()) {
    return InvalidArgument("expected an integer, got '" + text + "'");
  }
  if (v < min) return InvalidArgument("must be at least " + std::to_string(min) + ", got " + text);
  return v;
}

Result<bool> ParseBool(const std::string& text) {
  if (text == "true" || text == "1" || text == "yes" || text == "on") return true;
  if (text == "false" || text == "0" || text == "no" || text == "off") return false;
  return InvalidArgument("expected true or false, got '" + text + "'");
}

template <typename T, T ServerConfig::*Field>
Status SetString(ServerConfig& c, const std::string& v) {
  c.*Field = v;
  return Status::Ok();
}

template <typename T, T ServerConfig::*Field, int64_t Min>
Status SetInt(ServerConfig& c, const std::string& v) {
  PM_ASSIGN_OR_RETURN(int64_t n, ParseInt(v, Min));
  if constexpr (std::is_same_v<T, int>) {
    if (n > 1'000'000) return InvalidArgument("must be at most 1000000, got " + v);
  }
  c.*Field = static_cast<T>(n);
  return Status::Ok();
}

template <bool ServerConfig::*Field>
Status SetBool(ServerConfig& c, const std::string& v) {
  PM_ASSIGN_OR_RETURN(c.*Field, ParseBool(v));
  return Status::Ok();
}

Status SetLogLevel(ServerConfig& c, const std::string& v) {
  if (v != "trace" && v != "debug" && v != "info" && v != "warn" && v != "error") {
    return InvalidArgument("expected trace, debug, info, warn or error, got '" + v + "'");
  }
  c.log_level = v;
  return Status::Ok();
}

struct Spec {
  SettingInfo info;
  Setter set;
};

const std::vector<Spec>& Specs() {
  static const std::vector<Spec> specs = {
      {{"data_dir", false, "escrow directory (database, blobs)"},
       &SetString<std::string, &ServerConfig::data_dir>},
      {{"database", false,
        "PostgreSQL URL for the escrow's rows, shared by several servers (default: SQLite in "
        "DATA_DIR/escrow.db)"},
       &SetString<std::string, &ServerConfig::database>},
      {{"master_key_file", false,
        "master key file (default: $POINTMARK_MASTER_KEY, else DATA_DIR.master.key)"},
       &SetString<std::string, &ServerConfig::master_key_file>},
      {{"allow_master_key_in_data_dir", true,
        "accept a master key file inside the data dir (then every copy of the data dir holds "
        "the key too)"},
       &SetBool<&ServerConfig::allow_master_key_in_data_dir>},
      {{"allow_paper_prng", true,
        "let Embed use params.prng=paper (the paper's RAN3 + CRC-32: weak, for reproducing it)"},
       &SetBool<&ServerConfig::allow_paper_prng>},
      {{"listen", false, "HOST:PORT to listen on (default 127.0.0.1:50051)"},
       &SetString<std::string, &ServerConfig::listen>},
      {{"tls_cert", false, "server certificate chain (PEM); enables TLS with --tls-key"},
       &SetString<std::string, &ServerConfig::tls_cert>},
      {{"tls_key", false, "server private key (PEM)"},
       &SetString<std::string, &ServerConfig::tls_key>},
      {{"tls_client_ca", false, "CA (PEM) client certificates must chain to (mTLS)"},
       &SetString<std::string, &ServerConfig::tls_client_ca>},
      {{"allow_insecure_remote", true, "allow a non-loopback address without TLS"},
       &SetBool<&ServerConfig::allow_insecure_remote>},
      {{"max_upload_bytes", false, "largest upload in bytes (default 268435456)"},
       &SetInt<uint64_t, &ServerConfig::max_upload_bytes, 1>},
      {{"upload_budget_bytes", false,
        "bytes all uploads in flight may buffer together; past it a stream is refused "
        "RESOURCE_EXHAUSTED (default 1073741824)"},
       &SetInt<uint64_t, &ServerConfig::upload_budget_bytes, 1>},
      {{"upload_idle_seconds", false,
        "cancel an upload stream that sends nothing for N seconds (default 60)"},
       &SetInt<int, &ServerConfig::upload_idle_seconds, 1>},
      {{"max_call_seconds", false,
        "cancel an Embed/Verify/Identify call running N seconds, whatever its deadline "
        "(default 3600)"},
       &SetInt<int, &ServerConfig::max_call_seconds, 1>},
      {{"keepalive_seconds", false,
        "ping a peer with calls open after N seconds without traffic (default 60)"},
       &SetInt<int, &ServerConfig::keepalive_seconds, 1>},
      {{"keepalive_timeout_seconds", false,
        "close a connection whose peer does not answer a ping within N seconds (default 20)"},
       &SetInt<int, &ServerConfig::keepalive_timeout_seconds, 1>},
      {{"max_connection_idle_seconds", false,
        "close a connection without calls for N seconds (default 900)"},
       &SetInt<int, &ServerConfig::max_connection_idle_seconds, 1>},
      {{"max_connection_age_seconds", false,
        "send GOAWAY to a connection N seconds old, so clients reconnect and rebalance "
        "(default 3600)"},
       &SetInt<int, &ServerConfig::max_connection_age_seconds, 1>},
      {{"max_connection_age_grace_seconds", false,
        "calls on a connection past its age get N seconds more to end (default 600)"},
       &SetInt<int, &ServerConfig::max_connection_age_grace_seconds, 1>},
      {{"max_points", false, "largest cloud in points (default 5000000)"},
       &SetInt<int64_t, &ServerConfig::max_points, 1>},
      {{"workers", false, "heavy steps at once (default 0 = number of cores)"},
       &SetInt<int, &ServerConfig::workers, 0>},
      {{"core_threads", false, "threads per Embed/Verify (default 0 = number of cores)"},
       &SetInt<int, &ServerConfig::core_threads, 0>},
      {{"basis_cache_budget_bytes", false,
        "bytes the eigenvector cache may hold over all assets; least recently used dropped "
        "first, recomputed on Verify (default -1 = no limit; 0 = no cache)"},
       &SetInt<int64_t, &ServerConfig::basis_cache_budget_bytes, -1>},
      {{"malloc_arenas", false,
        "glibc malloc arenas, fewer keep less freed memory (default 2; 0 = glibc's default; "
        "MALLOC_ARENA_MAX wins)"},
       &SetInt<int, &ServerConfig::malloc_arenas, 0>},
      {{"max_streams", false, "Embed/Verify streams open at once (default 32)"},
       &SetInt<int, &ServerConfig::max_streams, 1>},
      {{"shutdown_grace_seconds", false, "grace for in-flight calls on SIGTERM (default 30)"},
       &SetInt<int, &ServerConfig::shutdown_grace_seconds, 0>},
      {{"identify_budget_seconds", false,
        "time budget of Identify's shape ranking, seconds (default 2)"},
       &SetInt<int, &ServerConfig::identify_budget_seconds, 1>},
      {{"gc_interval_seconds", false,
        "blob garbage collection every N seconds (default 3600; 0 = off)"},
       &SetInt<int, &ServerConfig::gc_interval_seconds, 0>},
      {{"audit_head_log_seconds", false,
        "log the audit head (an anchor for `audit verify --anchor`) every N seconds "
        "(default 3600; 0 = at start only)"},
       &SetInt<int, &ServerConfig::audit_head_log_seconds, 0>},
      {{"log_level", false, "trace, debug, info, warn or error (default info)"}, &SetLogLevel},
  };
  return specs;
}

const Spec* FindSpec(const std::string& key) {
  for (const Spec& s : Specs()) {
    if (s.info.key == key) return &s;
  }
  return nullptr;
}

Status Apply(ServerConfig& config, const Spec& spec, const std::string& value,
             const std::string& source) {
  Status s = spec.set(config, value);
  if (!s.ok()) return s.WithContext(spec.info.key + " from " + source);
  return Status::Ok();
}

}  // namespace

int ServerConfig::effective_workers() const {
  if (workers > 0) return workers;
  return AvailableCpus();
}

std::string ServerConfig::MasterKeyPath() const {
  if (!master_key_file.empty()) return master_key_file;
  std::string dir = data_dir;
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  return dir + ".master.key";
}

bool ServerConfig::InsideDataDir(const std::string& path) const {
  std::error_code ec;
  const std::filesystem::path dir = std::filesystem::weakly_canonical(data_dir, ec);
  if (ec) return false;
  const std::filesystem::path file = std::filesystem::weakly_canonical(path, ec);
  if (ec) return false;
  const std::string d = dir.string(), f = file.string();
  return f.size() > d.size() && f.compare(0, d.size(), d) == 0 &&
         (d.back() == '/' || f[d.size()] == '/');
}

const std::vector<SettingInfo>& Settings() {
  static const std::vector<SettingInfo> infos = [] {
    std::vector<SettingInfo> out;
    for (const Spec& s : Specs()) out.push_back(s.info);
    return out;
  }();
  return infos;
}

std::string FlagName(const std::string& key) {
  std::string out = "--" + key;
  for (char& ch : out) {
    if (ch == '_') ch = '-';
  }
  return out;
}

std::string EnvName(const std::string& key) {
  std::string out = "POINTMARK_";
  for (char ch : key) out += static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return out;
}

EnvLookup ProcessEnv() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (v == nullptr) return std::nullopt;
    return std::string(v);
  };
}

Result<ServerConfig> ResolveConfig(const FlagValues& flags, const EnvLookup& env,
                                   const std::optional<std::string>& config_file_text) {
  ServerConfig config;
  if (config_file_text.has_value()) {
    nlohmann::json doc =
        nlohmann::json::parse(*config_file_text, nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded() || !doc.is_object()) {
      return InvalidArgument("config file: expected a JSON object of settings");
    }
    for (const auto& [key, value] : doc.items()) {
      const Spec* spec = FindSpec(key);
      if (spec == nullptr) return InvalidArgument("config file: unknown setting '" + key + "'");
      std::string text;
      if (value.is_string()) {
        text = value.get<std::string>();
      } else if (value.is_boolean()) {
        text = value.get<bool>() ? "true" : "false";
      } else if (value.is_number_integer()) {
        text = value.dump();
      } else {
        return InvalidArgument("config file: " + key + ": expected a string, integer or boolean");
      }
      PM_RETURN_IF_ERROR(Apply(config, *spec, text, "config file"));
    }
  }
  for (const Spec& spec : Specs()) {
    std::string name = EnvName(spec.info.key);
    std::optional<std::string> v = env ? env(name) : std::nullopt;
    if (v.has_value() && !v->empty()) PM_RETURN_IF_ERROR(Apply(config, spec, *v, name));
  }
  for (const auto& [key, value] : flags) {
    const Spec* spec = FindSpec(key);
    if (spec == nullptr) return InvalidArgument("unknown setting '" + key + "'");
    PM_RETURN_IF_ERROR(Apply(config, *spec, value, FlagName(key)));
  }
  return config;
}

bool IsLoopbackHost(const std::string& host_port) {
  size_t colon = host_port.rfind(':');
  std::string host = colon == std::string::npos ? host_port : host_port.substr(0, colon);
  if (host == "localhost" || host == "[::1]" || host == "::1") return true;
  if (host.rfind("127.", 0) != 0) return false;
  // 127.a.b.c with digits only.
  int dots = 0;
  for (char ch : host) {
    if (ch == '.') {
      ++dots;
    } else if (ch < '0' || ch > '9') {
      return false;
    }
  }
  return dots == 3;
}

Status ValidateServeConfig(const ServerConfig& c) {
  if (c.data_dir.empty()) return InvalidArgument("data_dir is required (--data-dir)");
  if (c.upload_budget_bytes < c.max_upload_bytes) {
    return InvalidArgument("upload_budget_bytes (" + std::to_string(c.upload_budget_bytes) +
                           ") must be at least max_upload_bytes (" +
                           std::to_string(c.max_upload_bytes) + ")");
  }
  size_t colon = c.listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == c.listen.size()) {
    return InvalidArgument("listen must be HOST:PORT, got '" + c.listen + "'");
  }
  if (ParseInt(c.listen.substr(colon + 1), 0).ok() == false) {
    return InvalidArgument("listen port must be a number, got '" + c.listen + "'");
  }
  if (c.tls_cert.empty() != c.tls_key.empty()) {
    return InvalidArgument("tls_cert and tls_key go together: set both or neither");
  }
  if (!c.tls_client_ca.empty() && !c.tls()) {
    return InvalidArgument("tls_client_ca (mTLS) needs tls_cert and tls_key");
  }
  if (!c.tls() && !c.allow_insecure_remote && !IsLoopbackHost(c.listen)) {
    return FailedPrecondition("refusing to listen on " + c.listen +
                              " without TLS: pass --tls-cert/--tls-key, or "
                              "--allow-insecure-remote to accept plaintext from the network");
  }
  return Status::Ok();
}

}  // namespace pointmark::server
