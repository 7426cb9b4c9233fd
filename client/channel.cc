#include "client/channel.h"

#include <fstream>
#include <iostream>
#include <sstream>

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

namespace pointmark::client {
namespace {

std::optional<ConfigError> ReadPem(const std::string& path, const char* what, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  if (in) text << in.rdbuf();
  if (!in || text.str().empty()) {
    return ConfigError{ExitCode::kInput, std::string("cannot read ") + what + " " + path};
  }
  *out = text.str();
  return std::nullopt;
}

}  // namespace

std::optional<ConfigError> Connection::Open(const ClientConfig& config, const GlobalOptions& global,
                                            std::unique_ptr<Connection>* out) {
  if (!(global.timeout_seconds > 0)) {
    return ConfigError{ExitCode::kUsage, "--timeout must be positive"};
  }
  grpc::ChannelArguments args;
  args.SetUserAgentPrefix("pointmark-cli");
  // Claim pages carry full reports; keep well above gRPC's 4 MiB default.
  args.SetMaxReceiveMessageSize(256 << 20);

  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (config.tls) {
    grpc::SslCredentialsOptions ssl;
    if (!config.tls_ca.empty()) {
      if (auto err = ReadPem(config.tls_ca, "CA certificate", &ssl.pem_root_certs)) return err;
    }
    if (!config.tls_cert.empty()) {
      if (auto err = ReadPem(config.tls_cert, "client certificate", &ssl.pem_cert_chain)) {
        return err;
      }
      if (auto err = ReadPem(config.tls_key, "client key", &ssl.pem_private_key)) return err;
    }
    if (!config.tls_server_name.empty()) args.SetSslTargetNameOverride(config.tls_server_name);
    credentials = grpc::SslCredentials(ssl);
  } else {
    if (!config.token.empty() && !IsLoopback(config.server)) {
      std::cerr << "pointmark: warning: sending the token to " << config.server
                << " without TLS; use --tls-ca\n";
    }
    credentials = grpc::InsecureChannelCredentials();
  }
  auto channel = grpc::CreateCustomChannel(config.server, credentials, args);
  out->reset(new Connection(config, global, std::move(channel)));
  return std::nullopt;
}

void Connection::Prepare(grpc::ClientContext* context,
                         std::optional<std::chrono::milliseconds> timeout) const {
  const auto budget = timeout.value_or(
      std::chrono::milliseconds(static_cast<long long>(global_.timeout_seconds * 1000.0)));
  context->set_deadline(std::chrono::system_clock::now() + budget);
  if (!config_.token.empty()) context->AddMetadata("authorization", "Bearer " + config_.token);
}

}  // namespace pointmark::client
