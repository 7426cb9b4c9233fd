// pointmark: command-line client of pointmark-server. See docs/client.md.
#include <iostream>

#include <CLI/CLI.hpp>

#include "client/channel.h"
#include "client/command.h"
#include "client/exit_code.h"

namespace {

using namespace pointmark::client;

constexpr char kDescription[] =
    "pointmark: watermark 3D point clouds and verify suspects through pointmark-server.\n"
    "Settings come from flags, then POINTMARK_SERVER / POINTMARK_TOKEN / POINTMARK_TLS_CA /\n"
    "POINTMARK_CLIENT_CERT / POINTMARK_CLIENT_KEY, then the config file (--config, else\n"
    "$POINTMARK_CLIENT_CONFIG, else $XDG_CONFIG_HOME/pointmark/config.json or\n"
    "~/.config/pointmark/config.json), then defaults (server 127.0.0.1:50051, plaintext).";

void AddGlobalOptions(CLI::App& app, GlobalOptions* g) {
  const char* group = "Connection (may follow the subcommand)";
  app.add_option("--server", g->config.server, "HOST:PORT of pointmark-server")->group(group);
  app.add_option("--token", g->config.token,
                 "bearer token (prefer POINTMARK_TOKEN or the config file: flags show in ps)")
      ->group(group);
  app.add_option("--config", g->config.config_file, "JSON config file")->group(group);
  app.add_flag("--tls", g->config.tls, "use TLS with the system's root certificates")->group(group);
  app.add_option("--tls-ca", g->config.tls_ca,
                 "CA certificate (PEM) to verify the server; "
                 "implies TLS")
      ->group(group);
  app.add_option("--tls-cert", g->config.tls_cert, "client certificate (PEM) for mutual TLS")
      ->group(group);
  app.add_option("--tls-key", g->config.tls_key, "client private key (PEM) for mutual TLS")
      ->group(group);
  app.add_option("--tls-server-name", g->config.tls_server_name,
                 "name to expect in the server certificate (default: the host)")
      ->group(group);
  app.add_option("--timeout", g->timeout_seconds, "deadline of each call, seconds")
      ->capture_default_str()
      ->group(group);
  const char* output = "Output";
  app.add_flag("--json", g->json, "print one JSON document on stdout")->group(output);
  app.add_flag("--quiet,-q", g->quiet, "no progress bar (it is shown only on a terminal anyway)")
      ->group(output);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(kDescription, "pointmark");
  app.footer(ExitCodeHelp());
  app.fallthrough();  // global options are accepted after the subcommand too
  app.require_subcommand(1);
  app.set_version_flag("--version", "pointmark 0.1.0");

  GlobalOptions global;
  AddGlobalOptions(app, &global);
  Command chosen;
  AddWatermarkCommands(app, &chosen);
  AddAdminCommands(app, &chosen);
  AddHealthCommand(app, &chosen);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and a hint
    return ToInt(ExitCode::kUsage);
  }
  if (!chosen) return ReportError(ExitCode::kUsage, "no command given; see --help");

  ClientConfig config;
  if (auto err = ResolveConfig(global.config, ProcessEnvironment(), &config)) {
    return ReportError(err->code, err->message);
  }
  std::unique_ptr<Connection> connection;
  if (auto err = Connection::Open(config, global, &connection)) {
    return ReportError(err->code, err->message);
  }
  return chosen(*connection);
}
