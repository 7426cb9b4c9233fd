// Connection management of the real server (docs/api.md, "Connections"):
// keepalive finds a dead client, idle and old connections are closed. Each
// test reaches the server through a TcpRelay, which counts connections and
// sees the server close them.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "server_process.h"
#include "server_test_util.h"
#include "tcp_relay.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
using testing::Context;
using testing::ServerProcess;
using testing::TcpRelay;
using testing::TempDir;
using Clock = std::chrono::steady_clock;

// An Embed that declares `declared` bytes, sends one chunk and ends its upload;
// returns how the server ended it.
grpc::Status SmallEmbed(pb::WatermarkService::Stub& stub, const std::string& token,
                        uint64_t declared) {
  auto ctx = Context(token);
  auto call = stub.Embed(ctx.get());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("small.ply");
  header.mutable_header()->set_size_bytes(declared);
  pb::EmbedRequest chunk;
  chunk.mutable_chunk()->set_data(std::string(1000, 'x'));
  (void)call->Write(header);
  (void)call->Write(chunk);
  call->WritesDone();
  pb::EmbedResponse ignored;
  while (call->Read(&ignored)) {
  }
  return call->Finish();
}

bool ListKeys(const std::shared_ptr<grpc::Channel>& channel, const std::string& token) {
  pb::ListKeysResponse out;
  return pb::KeyService::NewStub(channel)
      ->ListKeys(Context(token).get(), pb::ListKeysRequest(), &out)
      .ok();
}

// Issue 14, finding 2: keepalive and connection age were fixed constants that
// no test exercised, so a client that died mid-upload was only known to free
// its budget after 80 s, by reading the code. With keepalive 1 s + 1 s, the
// server closes the dead client's connection, and the 2 MB it reserved in a
// 3 MB budget is free again for another client.
TEST(ConnectionTest, RegressionADeadClientsUploadReservationIsFreedByKeepalive) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(server.Start({"--keepalive-seconds", "1", "--keepalive-timeout-seconds", "1",
                            "--max-connection-idle-seconds", "1", "--upload-idle-seconds", "600",
                            "--max-upload-bytes", "2000000", "--upload-budget-bytes", "3000000"}))
      << server.Log();
  TcpRelay relay(server.port());
  ASSERT_TRUE(relay.ok());
  auto via_relay = grpc::CreateChannel(relay.address(), grpc::InsecureChannelCredentials());

  // A connection without calls is closed after max_connection_idle (1 s), and
  // the channel reconnects for the next call.
  ASSERT_TRUE(ListKeys(via_relay, admin));
  EXPECT_TRUE(relay.WaitClosedByServer(1, std::chrono::seconds(15)));
  ASSERT_TRUE(ListKeys(via_relay, admin));
  EXPECT_EQ(relay.accepted(), 2);

  // A holds 2 MB of the budget, then its peer goes silent.
  auto stub = pb::WatermarkService::NewStub(via_relay);
  auto a_ctx = Context(admin);
  auto a = stub->Embed(a_ctx.get());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("big.ply");
  header.mutable_header()->set_size_bytes(2'000'000);
  pb::EmbedRequest chunk;
  chunk.mutable_chunk()->set_data(std::string(100'000, 'x'));
  ASSERT_TRUE(a->Write(header));
  ASSERT_TRUE(a->Write(chunk));
  pb::EmbedResponse progress;
  ASSERT_TRUE(a->Read(&progress));  // the server holds A's reservation
  const int closed_before = relay.closed_by_server();
  relay.Freeze();
  const auto frozen_at = Clock::now();

  auto direct = pb::WatermarkService::NewStub(server.channel());
  grpc::Status b = SmallEmbed(*direct, admin, 2'000'000);
  EXPECT_EQ(b.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << b.error_message();

  // The server pings A's connection, gets no answer, and closes it.
  ASSERT_TRUE(relay.WaitClosedByServer(closed_before + 1, std::chrono::seconds(20)))
      << server.Log();
  const auto closed_after = Clock::now() - frozen_at;
  EXPECT_LT(closed_after, std::chrono::seconds(15));
  // A's handler unwinds and returns the reservation: the same upload now
  // gets past the budget to the next rule (fewer bytes than declared). The
  // direct channel's own connection may be closing for idleness meanwhile
  // (UNAVAILABLE), which a client retries.
  for (int attempt = 0; attempt < 50; ++attempt) {
    b = SmallEmbed(*direct, admin, 2'000'000);
    if (b.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED &&
        b.error_code() != grpc::StatusCode::UNAVAILABLE) {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(b.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << b.error_message();
  EXPECT_EQ(server.Log().find("upload idle"), std::string::npos) << server.Log();
  a_ctx->TryCancel();
  (void)a->Finish();
  EXPECT_EQ(server.Stop(), 0);
}

// An upload stream that outlives its connection's age plus the grace is ended
// by the server, long before its client's deadline; the channel reconnects.
TEST(ConnectionTest, OldConnectionsAreClosedAfterTheirCallsGrace) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(
      server.Start({"--max-connection-age-seconds", "1", "--max-connection-age-grace-seconds", "2",
                    "--upload-idle-seconds", "600"}))
      << server.Log();
  TcpRelay relay(server.port());
  ASSERT_TRUE(relay.ok());
  auto via_relay = grpc::CreateChannel(relay.address(), grpc::InsecureChannelCredentials());
  auto stub = pb::WatermarkService::NewStub(via_relay);

  const auto started = Clock::now();
  auto ctx = Context(admin, 120);
  auto call = stub->Embed(ctx.get());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("slow.ply");
  ASSERT_TRUE(call->Write(header));
  pb::EmbedResponse ignored;
  while (call->Read(&ignored)) {
  }
  const grpc::Status ended = call->Finish();
  const auto lasted = Clock::now() - started;
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::UNAVAILABLE) << ended.error_message();
  // Age 1 s (gRPC jitters it by up to 10 %) plus 2 s of grace.
  EXPECT_GE(lasted, std::chrono::milliseconds(2700));
  EXPECT_LT(lasted, std::chrono::seconds(20));
  EXPECT_EQ(server.Log().find("upload idle"), std::string::npos) << server.Log();

  ASSERT_TRUE(ListKeys(via_relay, admin));
  EXPECT_GE(relay.accepted(), 2);
  EXPECT_EQ(server.Stop(), 0);
}

}  // namespace
}  // namespace pointmark::server
