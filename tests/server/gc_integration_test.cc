// Blob garbage collection end to end: the real pointmark-server on a loopback
// port, the MaintenanceService.CollectGarbage RPC, the `pointmark gc` client
// command, and the periodic run of `serve --gc-interval-seconds`.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "server_process.h"
#include "server_test_util.h"
#include "storage/crypto.h"
#include "storage/database.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
namespace fs = std::filesystem;
using testing::Context;
using testing::ServerProcess;
using testing::TempDir;

// Every blob file (by hash) under `blobs`, tmp/ excluded.
std::set<std::string> BlobsOnDisk(const std::string& blobs) {
  std::set<std::string> out;
  for (const auto& fan : fs::directory_iterator(blobs)) {
    const std::string name = fan.path().filename().string();
    if (!fan.is_directory() || name.size() != 2) continue;
    for (const auto& file : fs::directory_iterator(fan.path())) {
      out.insert(name + file.path().filename().string());
    }
  }
  return out;
}

std::string BlobPath(const std::string& blobs, const std::string& hash) {
  return blobs + "/" + hash.substr(0, 2) + "/" + hash.substr(2);
}

void Age(const std::string& path) {
  fs::last_write_time(path, fs::file_time_type::clock::now() - std::chrono::hours(48));
}

// Writes `bytes` as a blob file the way a crashed Embed would leave it: under
// its hash, with no row naming it. Returns the hash.
std::string PlantOrphan(const std::string& blobs, const std::string& bytes, bool old) {
  const std::string hash = storage::Sha256Hex(bytes);
  fs::create_directories(blobs + "/" + hash.substr(0, 2));
  std::ofstream(BlobPath(blobs, hash), std::ios::binary) << bytes;
  if (old) Age(BlobPath(blobs, hash));
  return hash;
}

struct Embedded {
  grpc::Status status;
  pb::EmbedResult result;
  std::string marked;
};

Embedded EmbedCloud(pb::WatermarkService::Stub& stub, const std::string& token,
                    const std::string& bytes) {
  Embedded out;
  auto ctx = Context(token);
  auto stream = stub.Embed(ctx.get());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("cloud.ply");
  header.mutable_header()->set_size_bytes(bytes.size());
  pb::WatermarkParams* p = header.mutable_header()->mutable_params();
  p->set_bits(16);
  p->set_chip_rate(3);
  p->set_freq_usage(10);
  stream->Write(header);
  pb::EmbedRequest chunk;
  chunk.mutable_chunk()->set_data(bytes);
  stream->Write(chunk);
  stream->WritesDone();
  pb::EmbedResponse response;
  while (stream->Read(&response)) {
    if (response.has_result()) out.result = response.result();
    if (response.has_chunk()) out.marked += response.chunk().data();
  }
  out.status = stream->Finish();
  return out;
}

struct Verified {
  grpc::Status status;
  pb::VerifyReport report;
};

Verified VerifyCloud(pb::WatermarkService::Stub& stub, const std::string& token,
                     const std::string& asset_id, const std::string& bytes) {
  Verified out;
  auto ctx = Context(token);
  auto stream = stub.Verify(ctx.get());
  pb::VerifyRequest header;
  header.mutable_header()->set_asset_id(asset_id);
  header.mutable_header()->set_name("suspect.ply");
  stream->Write(header);
  pb::VerifyRequest chunk;
  chunk.mutable_chunk()->set_data(bytes);
  stream->Write(chunk);
  stream->WritesDone();
  pb::VerifyResponse response;
  while (stream->Read(&response)) {
    if (response.has_report()) out.report = response.report();
  }
  out.status = stream->Finish();
  return out;
}

std::string CreateToken(ServerProcess& server, const std::string& admin, const std::string& role) {
  auto tokens = pb::TokenService::NewStub(server.channel());
  pb::CreateTokenRequest req;
  req.set_role(role);
  pb::CreateTokenResponse resp;
  EXPECT_TRUE(tokens->CreateToken(Context(admin).get(), req, &resp).ok());
  return resp.secret();
}

TEST(GcIntegrationTest, RpcRemovesOldOrphansAndTheEmbeddedAssetStillVerifies) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_EQ(admin.rfind("pmk_", 0), 0u) << admin;
  // No periodic run: this test wants to see what the RPC alone does.
  ASSERT_TRUE(server.Start({"--gc-interval-seconds", "0"})) << server.Log();
  const std::string legal = CreateToken(server, admin, "legal");
  const std::string pipeline = CreateToken(server, admin, "pipeline");
  const std::string blobs = server.data_dir() + "/blobs";

  auto watermark = pb::WatermarkService::NewStub(server.channel());
  const std::string cloud = testing::SmoothSurfacePly(4000);
  Embedded asset = EmbedCloud(*watermark, pipeline, cloud);
  ASSERT_TRUE(asset.status.ok()) << asset.status.error_message();
  ASSERT_GT(asset.result.patches(), 1u);

  // After one Embed every blob on disk belongs to it: the original, the marked
  // copy, the record, the registration features, the identify signature and
  // one eigenvector cache blob per patch.
  const std::set<std::string> live = BlobsOnDisk(blobs);
  EXPECT_EQ(live.size(), 5 + asset.result.patches());
  EXPECT_TRUE(live.count(storage::Sha256Hex(cloud)));
  EXPECT_TRUE(live.count(asset.result.marked_sha256()));
  // Age everything, so only the references keep the asset's blobs.
  for (const std::string& hash : live) Age(BlobPath(blobs, hash));
  const std::string orphan_bytes(5000, 'x');
  const std::string old_orphan = PlantOrphan(blobs, orphan_bytes, /*old=*/true);
  const std::string young_orphan = PlantOrphan(blobs, "an upload still in flight", false);
  fs::create_directories(blobs + "/tmp");
  const std::string stale_temp = blobs + "/tmp/0123456789abcdef01234567.tmp";
  std::ofstream(stale_temp) << "interrupted";
  Age(stale_temp);

  auto maintenance = pb::MaintenanceService::NewStub(server.channel());
  pb::CollectGarbageResponse gc;
  grpc::Status s = maintenance->CollectGarbage(Context(admin).get(), {}, &gc);
  ASSERT_TRUE(s.ok()) << s.error_message() << "\n" << server.Log();
  EXPECT_EQ(gc.removed_blobs(), 1u);
  EXPECT_EQ(gc.removed_bytes(), orphan_bytes.size());
  EXPECT_EQ(gc.removed_temp_files(), 1u);
  EXPECT_EQ(gc.kept_referenced(), live.size());
  EXPECT_EQ(gc.kept_young(), 1u);
  EXPECT_EQ(gc.grace_seconds(), 86400u);
  EXPECT_FALSE(fs::exists(BlobPath(blobs, old_orphan)));
  EXPECT_FALSE(fs::exists(stale_temp));
  EXPECT_TRUE(fs::exists(BlobPath(blobs, young_orphan)));
  std::set<std::string> expected = live;
  expected.insert(young_orphan);
  EXPECT_EQ(BlobsOnDisk(blobs), expected);

  // Other roles may not collect.
  for (const std::string& token : {legal, pipeline}) {
    EXPECT_EQ(maintenance->CollectGarbage(Context(token).get(), {}, &gc).error_code(),
              grpc::StatusCode::PERMISSION_DENIED);
  }

  // The asset verifies from the escrow: original, record and every cached
  // basis survived (no eigenvector had to be recomputed).
  Verified v = VerifyCloud(*watermark, legal, asset.result.asset_id(), asset.marked);
  ASSERT_TRUE(v.status.ok()) << v.status.error_message();
  EXPECT_EQ(v.report.decision(), "present");
  EXPECT_TRUE(v.report.eigen_cache_used());
  EXPECT_TRUE(v.report.notes().empty());

  // The real client: a second run removes nothing; --json is one document.
  const std::string client = POINTMARK_CLIENT_BIN;
  if (fs::exists(client)) {
    auto run = [&](const std::string& token, const std::string& args, std::string* out) {
      return testing::RunCommand(client + " --server " + server.address() + " --token " + token +
                                     " " + args + " 2>/dev/null",
                                 out);
    };
    std::string out;
    ASSERT_EQ(run(admin, "gc --json", &out), 0) << out;
    nlohmann::json doc = nlohmann::json::parse(out, nullptr, false);
    ASSERT_TRUE(doc.is_object()) << out;
    EXPECT_EQ(doc.value("removed_blobs", -1), 0);
    EXPECT_EQ(doc.value("kept_referenced", -1), static_cast<int>(live.size()));
    EXPECT_EQ(doc.value("kept_young", -1), 1);
    EXPECT_EQ(doc.value("grace_seconds", -1), 86400);
    ASSERT_EQ(run(admin, "gc", &out), 0) << out;
    EXPECT_NE(out.find("kept_referenced: " + std::to_string(live.size())), std::string::npos)
        << out;
    EXPECT_EQ(run(legal, "gc", &out), 4) << out;  // PERMISSION_DENIED
  }

  // Audited: STARTED and the result per run, the chain intact; logged.
  auto claims = pb::ClaimService::NewStub(server.channel());
  pb::VerifyAuditLogResponse audit;
  ASSERT_TRUE(claims->VerifyAuditLog(Context(admin).get(), {}, &audit).ok());
  EXPECT_TRUE(audit.ok()) << audit.problem();
  EXPECT_EQ(server.Stop(), 0);
  const std::string log = server.Log();
  EXPECT_NE(log.find("rpc=CollectGarbage caller=tok_"), std::string::npos) << log;
  EXPECT_NE(log.find("gc trigger=rpc caller=tok_"), std::string::npos) << log;
  EXPECT_NE(log.find("removed_blobs=1 removed_bytes=5000"), std::string::npos) << log;
  EXPECT_EQ(log.find("gc trigger=periodic"), std::string::npos) << log;
  EXPECT_EQ(log.find("recomputing eigenvectors"), std::string::npos) << log;
  EXPECT_EQ(log.find(admin), std::string::npos);

  auto db = storage::Database::Open(server.data_dir() + "/escrow.db");
  ASSERT_TRUE(db.ok()) << db.status().ToString();
  auto started = db->QueryInt64(
      "SELECT COUNT(*) FROM audit_log WHERE rpc = 'CollectGarbage' AND result = 'STARTED'");
  ASSERT_TRUE(started.ok());
  auto finished = db->QueryInt64(
      "SELECT COUNT(*) FROM audit_log WHERE rpc = 'CollectGarbage' AND result LIKE 'OK removed%'");
  ASSERT_TRUE(finished.ok());
  EXPECT_GE(*started, 1);
  EXPECT_EQ(*started, *finished);
}

TEST(GcIntegrationTest, PeriodicRunRemovesOrphansAndSigtermStopsIt) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_EQ(admin.rfind("pmk_", 0), 0u) << admin;
  const std::string blobs = server.data_dir() + "/blobs";
  const std::string orphan = PlantOrphan(blobs, "left behind by a crash", /*old=*/true);
  ASSERT_TRUE(server.Start({"--gc-interval-seconds", "1"})) << server.Log();
  EXPECT_NE(server.Log().find("gc_interval_seconds=1"), std::string::npos) << server.Log();

  // The bound only turns a schedule that never runs into a failure.
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (fs::exists(BlobPath(blobs, orphan)) && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_FALSE(fs::exists(BlobPath(blobs, orphan))) << server.Log();
  EXPECT_EQ(server.Stop(), 0);
  const std::string log = server.Log();
  EXPECT_NE(log.find("gc trigger=periodic caller=system status=OK"), std::string::npos) << log;
  EXPECT_NE(log.find("removed_blobs=1 "), std::string::npos) << log;
  EXPECT_NE(log.find("shut down cleanly"), std::string::npos) << log;
}

}  // namespace
}  // namespace pointmark::server
