#include "client/client_config.h"

#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

namespace pointmark::client {
namespace {

namespace fs = std::filesystem;

// The settings found in the config file; nullopt = not there.
struct FileSettings {
  std::optional<std::string> server, token, tls_ca, tls_cert, tls_key, tls_server_name;
  std::optional<bool> tls;
};

std::optional<std::string> NonEmpty(std::optional<std::string> value) {
  if (value && value->empty()) return std::nullopt;
  return value;
}

// Picks the config file: explicit (must exist) or default (may be absent).
struct ConfigLocation {
  std::string path;
  bool required = false;
};

ConfigLocation LocateConfig(const ConfigFlags& flags, const EnvLookup& env) {
  if (!flags.config_file.empty()) return {flags.config_file, true};
  if (auto p = NonEmpty(env("POINTMARK_CLIENT_CONFIG"))) return {*p, true};
  if (auto xdg = NonEmpty(env("XDG_CONFIG_HOME")); xdg && fs::path(*xdg).is_absolute()) {
    return {(fs::path(*xdg) / "pointmark" / "config.json").string(), false};
  }
  if (auto home = NonEmpty(env("HOME"))) {
    return {(fs::path(*home) / ".config" / "pointmark" / "config.json").string(), false};
  }
  return {};
}

std::optional<ConfigError> ReadConfigFile(const std::string& path, FileSettings* out) {
  std::ifstream in(path);
  if (!in) return ConfigError{ExitCode::kInput, "cannot read config file " + path};
  nlohmann::json doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return ConfigError{ExitCode::kInput, "config file " + path + " is not a JSON object"};
  }
  // Relative certificate paths are relative to the file, so a config directory
  // can be moved as a whole.
  const fs::path base = fs::absolute(fs::path(path)).parent_path();
  for (const auto& [key, value] : doc.items()) {
    auto bad_type = [&](const char* want) {
      return ConfigError{ExitCode::kInput,
                         "config file " + path + ": \"" + key + "\" must be a " + want};
    };
    if (key == "tls") {
      if (!value.is_boolean()) return bad_type("boolean");
      out->tls = value.get<bool>();
      continue;
    }
    std::optional<std::string>* slot = nullptr;
    bool is_path = false;
    if (key == "server") slot = &out->server;
    if (key == "token") slot = &out->token;
    if (key == "tls_server_name") slot = &out->tls_server_name;
    if (key == "tls_ca") slot = &out->tls_ca, is_path = true;
    if (key == "tls_cert") slot = &out->tls_cert, is_path = true;
    if (key == "tls_key") slot = &out->tls_key, is_path = true;
    if (slot == nullptr) {
      return ConfigError{ExitCode::kInput,
                         "config file " + path + ": unknown key \"" + key +
                             "\" (known: server, token, tls, tls_ca, tls_cert, tls_key, "
                             "tls_server_name)"};
    }
    if (!value.is_string()) return bad_type("string");
    std::string s = value.get<std::string>();
    if (is_path && !s.empty() && fs::path(s).is_relative()) s = (base / s).string();
    *slot = NonEmpty(s);
  }
  if (out->token) {
    struct stat st;
    if (::stat(path.c_str(), &st) == 0 && (st.st_mode & 077) != 0) {
      std::cerr << "pointmark: warning: " << path
                << " holds a token and is readable by others; run chmod 600 on it\n";
    }
  }
  return std::nullopt;
}

}  // namespace

EnvLookup ProcessEnvironment() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (v == nullptr) return std::nullopt;
    return std::string(v);
  };
}

std::optional<ConfigError> ResolveConfig(const ConfigFlags& flags, const EnvLookup& env,
                                         ClientConfig* config) {
  FileSettings file;
  const ConfigLocation where = LocateConfig(flags, env);
  if (!where.path.empty()) {
    std::error_code ec;
    const bool exists = fs::exists(where.path, ec);
    if (exists || where.required) {
      if (auto err = ReadConfigFile(where.path, &file)) return err;
      config->config_file = where.path;
    }
  }

  // flag > environment > file > default.
  auto pick = [&](const std::string& flag, const char* env_name,
                  const std::optional<std::string>& from_file, std::string* field) {
    if (!flag.empty()) {
      *field = flag;
    } else if (auto v = NonEmpty(env(env_name))) {
      *field = *v;
    } else if (from_file) {
      *field = *from_file;
    }
  };
  pick(flags.server, "POINTMARK_SERVER", file.server, &config->server);
  pick(flags.token, "POINTMARK_TOKEN", file.token, &config->token);
  pick(flags.tls_ca, "POINTMARK_TLS_CA", file.tls_ca, &config->tls_ca);
  pick(flags.tls_cert, "POINTMARK_CLIENT_CERT", file.tls_cert, &config->tls_cert);
  pick(flags.tls_key, "POINTMARK_CLIENT_KEY", file.tls_key, &config->tls_key);
  pick(flags.tls_server_name, "POINTMARK_TLS_SERVER_NAME", file.tls_server_name,
       &config->tls_server_name);

  if (config->tls_cert.empty() != config->tls_key.empty()) {
    return ConfigError{ExitCode::kUsage,
                       "--tls-cert and --tls-key must be given together (mutual TLS)"};
  }
  config->tls =
      flags.tls || file.tls.value_or(false) || !config->tls_ca.empty() || !config->tls_cert.empty();
  return std::nullopt;
}

bool IsLoopback(const std::string& server) {
  std::string host = server;
  // Strip a gRPC scheme such as "dns:///" or "ipv4:".
  if (auto p = host.find(":///"); p != std::string::npos) host = host.substr(p + 4);
  if (host.rfind("ipv4:", 0) == 0 || host.rfind("ipv6:", 0) == 0) host = host.substr(5);
  if (host.rfind("unix:", 0) == 0) return true;
  if (!host.empty() && host.front() == '[') {
    host = host.substr(1, host.find(']') - 1);
  } else if (auto c = host.rfind(':'); c != std::string::npos && host.find(':') == c) {
    host = host.substr(0, c);
  }
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

}  // namespace pointmark::client
