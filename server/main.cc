// pointmark-server: `init` creates an escrow, `serve` runs the gRPC server,
// `admin-token` is the offline break-glass for a lost admin token, `migrate`
// copies an SQLite escrow into PostgreSQL.
// Settings come from flags > POINTMARK_* environment > JSON config file >
// defaults (server/config.h; docs/api.md lists them).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <CLI/CLI.hpp>
#include <cstdlib>

#include <algorithm>
#include <iostream>
#include <map>

#include "core/io/cloud_io.h"
#include "server/config.h"
#include "server/server_app.h"

namespace {

using pointmark::Status;
namespace server = pointmark::server;

// Registers the settings named in `keys` on `command`, capturing their values.
void AddSettings(CLI::App* command, const std::vector<std::string>& keys,
                 std::map<std::string, std::string>* values,
                 std::map<std::string, CLI::Option*>* options) {
  for (const server::SettingInfo& s : server::Settings()) {
    if (!keys.empty() && std::find(keys.begin(), keys.end(), s.key) == keys.end()) continue;
    std::string help = s.help + " [env " + server::EnvName(s.key) + "]";
    CLI::Option* opt = s.boolean
                           ? command->add_flag(server::FlagName(s.key))->description(help)
                           : command->add_option(server::FlagName(s.key), (*values)[s.key], help);
    (*options)[s.key] = opt;
  }
}

int Fail(const Status& status) {
  spdlog::error("{}", status.ToString());
  return status.code() == pointmark::StatusCode::kInvalidArgument ? 2 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  // pointmark runs BLAS on the calling thread only (core/blas_lapack.h): no
  // OpenBLAS thread pool when it is opened. A value the caller chose is kept.
  setenv("OPENBLAS_NUM_THREADS", "1", /*overwrite=*/0);
  // The master key, unsealed watermark keys and tokens live in this process's
  // memory: no core dumps, and no ptrace or /proc/PID/mem by same-uid processes.
  const rlimit no_core{0, 0};
  (void)setrlimit(RLIMIT_CORE, &no_core);
  (void)prctl(PR_SET_DUMPABLE, 0, 0, 0, 0);
  spdlog::set_default_logger(spdlog::stderr_color_mt("pointmark"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e%z %l %v");

  CLI::App app{"pointmark-server: watermark escrow and verification service"};
  app.require_subcommand(1);
  app.fallthrough();  // --config may follow the subcommand
  std::string config_file;
  app.add_option("--config", config_file, "JSON config file [env POINTMARK_CONFIG]")
      ->envname("POINTMARK_CONFIG");

  std::map<std::string, std::string> values;
  std::map<std::string, CLI::Option*> init_options, serve_options, admin_token_options;
  CLI::App* init =
      app.add_subcommand("init",
                         "create an escrow: database, master key, key "
                         "'default', first admin token (last stdout line, or --token-file)");
  AddSettings(init, {"data_dir", "database", "master_key_file", "log_level"}, &values,
              &init_options);
  CLI::App* serve = app.add_subcommand("serve", "serve the gRPC API until SIGTERM/SIGINT");
  AddSettings(serve, {}, &values, &serve_options);
  CLI::App* admin_token = app.add_subcommand(
      "admin-token",
      "break-glass: create an admin token offline (the server must be stopped; needs the "
      "master key; audited as caller 'break-glass'); the token is the last stdout line, or "
      "--token-file");
  AddSettings(admin_token, {"data_dir", "database", "master_key_file", "log_level"}, &values,
              &admin_token_options);
  std::map<std::string, CLI::Option*> migrate_options;
  CLI::App* migrate = app.add_subcommand(
      "migrate",
      "copy an SQLite escrow into an empty PostgreSQL database (the server must be stopped), "
      "checked by row counts and the audit chain");
  std::string from_data_dir;
  migrate->add_option("--from-data-dir", from_data_dir, "the SQLite escrow's data dir")->required();
  AddSettings(migrate, {"database", "master_key_file", "log_level"}, &values, &migrate_options);
  std::string token_file;
  for (CLI::App* command : {init, admin_token}) {
    command->add_option("--token-file", token_file,
                        "write the admin token to this new file (mode 0600) instead of stdout");
  }
  std::string token_name = "break-glass admin";
  admin_token->add_option("--name", token_name, "label of the new token")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const auto& given = init->parsed()          ? init_options
                      : admin_token->parsed() ? admin_token_options
                      : migrate->parsed()     ? migrate_options
                                              : serve_options;
  server::FlagValues flags;
  for (const auto& [key, opt] : given) {
    if (opt->count() == 0) continue;
    bool boolean = false;
    for (const server::SettingInfo& s : server::Settings()) boolean |= s.key == key && s.boolean;
    flags[key] = boolean ? "true" : values[key];
  }
  if (migrate->parsed()) flags["data_dir"] = from_data_dir;
  std::optional<std::string> file_text;
  if (!config_file.empty()) {
    auto text = pointmark::ReadFileToString(config_file);
    if (!text.ok()) return Fail(text.status().WithContext("config file " + config_file));
    file_text = std::move(text).value();
  }
  auto config = server::ResolveConfig(flags, server::ProcessEnv(), file_text);
  if (!config.ok()) return Fail(config.status());
  spdlog::set_level(spdlog::level::from_str(config->log_level));

  Status status = init->parsed() ? server::RunInit(*config, std::cout, token_file)
                  : admin_token->parsed()
                      ? server::RunAdminToken(*config, token_name, std::cout, token_file)
                  : migrate->parsed() ? server::RunMigrate(*config, std::cout)
                                      : server::RunServe(*config);
  if (!status.ok()) return Fail(status);
  return 0;
}
