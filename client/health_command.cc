// `pointmark health`: the standard grpc.health.v1 Check, for container and
// orchestrator probes. Needs no token.
#include <iostream>

#include <nlohmann/json.hpp>

#include "client/command.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace pointmark::client {
namespace {

namespace hv1 = ::grpc::health::v1;

struct HealthOptions {
  std::string service;  // empty = the whole server
};

// A probe must answer quickly: without an explicit --timeout, 5 s.
constexpr std::chrono::milliseconds kDefaultProbeTimeout(5000);

int RunHealth(const HealthOptions& o, const Connection& conn, bool timeout_given) {
  auto stub = hv1::Health::NewStub(conn.channel());
  grpc::ClientContext context;
  conn.Prepare(&context, timeout_given ? std::nullopt : std::optional(kDefaultProbeTimeout));
  hv1::HealthCheckRequest req;
  req.set_service(o.service);
  hv1::HealthCheckResponse resp;
  const grpc::Status s = stub->Check(&context, req, &resp);
  if (!s.ok()) return ReportRpcError("health", s, conn.config().server);
  const std::string status = hv1::HealthCheckResponse::ServingStatus_Name(resp.status());
  if (conn.global().json) {
    std::cout << nlohmann::ordered_json{{"service", o.service}, {"status", status}}.dump(2) << "\n";
  } else {
    std::cout << status << "\n";
  }
  return ToInt(resp.status() == hv1::HealthCheckResponse::SERVING ? ExitCode::kOk
                                                                  : ExitCode::kNegative);
}

}  // namespace

void AddHealthCommand(CLI::App& app, Command* chosen) {
  auto o = std::make_shared<HealthOptions>();
  CLI::App* cmd = app.add_subcommand(
      "health",
      "Ask the server's grpc.health.v1 service whether it is SERVING (exit 0) or not (exit 1).\n"
      "Needs no token. Default deadline 5 s unless --timeout is given.");
  cmd->add_option("--service", o->service,
                  "service to ask about, e.g. pointmark.v1.WatermarkService (default: server)");
  CLI::App* root = &app;
  cmd->callback([o, chosen, root] {
    const bool timeout_given = root->get_option("--timeout")->count() > 0;
    *chosen = [o, timeout_given](const Connection& c) { return RunHealth(*o, c, timeout_given); };
  });
}

}  // namespace pointmark::client
