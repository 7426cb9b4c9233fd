// Where the client connects and with which credentials.
//
// Each setting is taken from the first source that has it:
//   1. command-line flags (--server, --token, --tls-ca, ...)
//   2. environment (POINTMARK_SERVER, POINTMARK_TOKEN, POINTMARK_TLS_CA,
//      POINTMARK_CLIENT_CERT, POINTMARK_CLIENT_KEY, POINTMARK_TLS_SERVER_NAME;
//      the client certificate variables are not POINTMARK_TLS_CERT/KEY because
//      pointmark-server reads those as its own certificate, and both programs
//      share one environment in the container's health check)
//   3. the config file: --config FILE, else $POINTMARK_CLIENT_CONFIG, else
//      $XDG_CONFIG_HOME/pointmark/config.json, else ~/.config/pointmark/config.json
//      (a JSON object with the keys server, token, tls, tls_ca, tls_cert,
//      tls_key, tls_server_name; relative paths are relative to the file)
//   4. the built-in default (server 127.0.0.1:50051, plaintext, no token).
// An empty flag or variable counts as unset. A file named explicitly must
// exist; the default locations may be absent.
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "client/exit_code.h"

namespace pointmark::client {

inline constexpr char kDefaultServer[] = "127.0.0.1:50051";

struct ClientConfig {
  std::string server = kDefaultServer;  // host:port, as understood by gRPC
  std::string token;                    // bearer token; empty = send none
  bool tls = false;                     // true when any tls_* is set or --tls was given
  std::string tls_ca;                   // PEM roots; empty with tls = system roots
  std::string tls_cert;                 // client certificate (mTLS), PEM
  std::string tls_key;                  // its private key, PEM; set with tls_cert or not at all
  std::string tls_server_name;          // expected name in the server certificate; empty = host
  std::string config_file;              // the file that was read; empty = none
};

// The flag values as parsed; empty strings mean "not given".
struct ConfigFlags {
  std::string server;
  std::string token;
  bool tls = false;
  std::string tls_ca;
  std::string tls_cert;
  std::string tls_key;
  std::string tls_server_name;
  std::string config_file;
};

struct ConfigError {
  ExitCode code = ExitCode::kInput;
  std::string message;
};

// Returns the value of an environment variable, or nullopt when unset.
using EnvLookup = std::function<std::optional<std::string>(const std::string& name)>;

// The process environment as an EnvLookup.
EnvLookup ProcessEnvironment();

// Merges the four sources above into `*config`. Fails with kInput when the
// config file is unreadable, is not a JSON object, has an unknown key or a
// value of the wrong type, and with kUsage when only one of tls_cert/tls_key
// is set. Warns on stderr when a file holding a token is readable by others.
std::optional<ConfigError> ResolveConfig(const ConfigFlags& flags, const EnvLookup& env,
                                         ClientConfig* config);

// True when `server` names the loopback interface (127.0.0.0/8, ::1, localhost).
bool IsLoopback(const std::string& server);

}  // namespace pointmark::client
