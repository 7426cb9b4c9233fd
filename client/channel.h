// A ready-to-use connection: the resolved configuration, one gRPC channel and
// the per-call settings every command applies (deadline, bearer token).
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include <grpcpp/channel.h>
#include <grpcpp/client_context.h>

#include "client/client_config.h"

namespace pointmark::client {

// Settings shared by all subcommands, from the global flags.
struct GlobalOptions {
  ConfigFlags config;
  double timeout_seconds = 600;  // deadline of each call; generous for large clouds
  bool json = false;             // print one JSON document on stdout instead of text
  bool quiet = false;            // no progress display even on a terminal
};

class Connection {
 public:
  // Builds the channel (no network traffic yet: gRPC connects on first call).
  // Fails with kInput when a TLS file cannot be read. Warns on stderr when a
  // token would travel in plaintext to a non-loopback address.
  static std::optional<ConfigError> Open(const ClientConfig& config, const GlobalOptions& global,
                                         std::unique_ptr<Connection>* out);

  const ClientConfig& config() const { return config_; }
  const GlobalOptions& global() const { return global_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }

  // Sets the deadline (`timeout`, or --timeout when unset) and the token.
  void Prepare(grpc::ClientContext* context,
               std::optional<std::chrono::milliseconds> timeout = std::nullopt) const;

 private:
  Connection(ClientConfig config, GlobalOptions global, std::shared_ptr<grpc::Channel> channel)
      : config_(std::move(config)), global_(std::move(global)), channel_(std::move(channel)) {}

  ClientConfig config_;
  GlobalOptions global_;
  std::shared_ptr<grpc::Channel> channel_;
};

}  // namespace pointmark::client
