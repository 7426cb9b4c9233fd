// Several real pointmark-server processes on one PostgreSQL database and one
// shared blob directory, as replicas behind a load balancer run (issue 17):
// the server the test starts (storage/testing/postgres_server.h), real gRPC
// over loopback, and the guarantees docs/storage.md states across replicas.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <map>
#include <set>
#include <thread>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "rpc_calls.h"
#include "server_process.h"
#include "server_test_util.h"
#include "storage/testing/postgres_server.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
using testing::Context;
using testing::EmbedBytes;
using testing::EmbedCall;
using testing::ServerProcess;
using testing::SmoothSurfacePly;
using testing::TempDir;
using testing::VerifyBytes;
using testing::VerifyCall;

constexpr int kReplicas = 3;

class ReplicasTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Result<storage::testing::PostgresServer*> pg = storage::testing::PostgresServer::Shared();
    ASSERT_TRUE(pg.ok()) << pg.status().ToString();
    Result<std::string> url = (*pg)->CreateDatabase((*pg)->UniqueName("replicas"));
    ASSERT_TRUE(url.ok()) << url.status().ToString();
    url_ = new std::string(*url);
    dir_ = new TempDir();
    const std::string data = dir_->path() + "/blobs";
    for (int r = 0; r < kReplicas; ++r) replicas_[r] = new ServerProcess(data);
    admin_ = new std::string(replicas_[0]->Init({"--database", *url_}));
    ASSERT_EQ(admin_->rfind("pmk_", 0), 0u) << *admin_;
    for (int r = 0; r < kReplicas; ++r) {
      ASSERT_TRUE(replicas_[r]->Start({"--database", *url_})) << replicas_[r]->Log();
    }
    pb::CreateTokenRequest req;
    req.set_name("pipeline");
    req.set_role("pipeline");
    pb::CreateTokenResponse resp;
    ASSERT_TRUE(Tokens(1)->CreateToken(Context(*admin_).get(), req, &resp).ok());
    pipeline_ = new std::string(resp.secret());
    req.set_role("legal");
    ASSERT_TRUE(Tokens(2)->CreateToken(Context(*admin_).get(), req, &resp).ok());
    legal_ = new std::string(resp.secret());
  }
  static void TearDownTestSuite() {
    for (auto*& r : replicas_) {
      delete r;
      r = nullptr;
    }
    delete dir_;
    delete url_;
    delete admin_;
    delete pipeline_;
    delete legal_;
  }

  static std::unique_ptr<pb::WatermarkService::Stub> Watermark(int r) {
    return pb::WatermarkService::NewStub(replicas_[r]->channel());
  }
  static std::unique_ptr<pb::TokenService::Stub> Tokens(int r) {
    return pb::TokenService::NewStub(replicas_[r]->channel());
  }
  static std::unique_ptr<pb::AssetService::Stub> Assets(int r) {
    return pb::AssetService::NewStub(replicas_[r]->channel());
  }
  static std::unique_ptr<pb::KeyService::Stub> Keys(int r) {
    return pb::KeyService::NewStub(replicas_[r]->channel());
  }
  static std::unique_ptr<pb::ClaimService::Stub> Claims(int r) {
    return pb::ClaimService::NewStub(replicas_[r]->channel());
  }
  static pb::VerifyAuditLogResponse VerifyAudit(int r) {
    pb::VerifyAuditLogResponse resp;
    grpc::Status s =
        Claims(r)->VerifyAuditLog(Context(*admin_).get(), pb::VerifyAuditLogRequest(), &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return resp;
  }

  static std::string* url_;
  static TempDir* dir_;
  static ServerProcess* replicas_[kReplicas];
  static std::string *admin_, *pipeline_, *legal_;
};

std::string* ReplicasTest::url_ = nullptr;
TempDir* ReplicasTest::dir_ = nullptr;
ServerProcess* ReplicasTest::replicas_[kReplicas] = {};
std::string *ReplicasTest::admin_ = nullptr, *ReplicasTest::pipeline_ = nullptr,
            *ReplicasTest::legal_ = nullptr;

TEST_F(ReplicasTest, EmbedThroughOneReplicaVerifiesThroughAnother) {
  const std::string cloud = SmoothSurfacePly(4000, 31);
  EmbedCall e = EmbedBytes(*Watermark(0), *pipeline_, cloud, "one-then-another");
  ASSERT_TRUE(e.status.ok()) << e.status.error_message();
  VerifyCall v = VerifyBytes(*Watermark(1), *legal_, e.result.asset_id(), e.marked);
  ASSERT_TRUE(v.status.ok()) << v.status.error_message();
  EXPECT_EQ(v.report.decision(), "present");
  VerifyCall unmarked = VerifyBytes(*Watermark(2), *legal_, e.result.asset_id(), cloud);
  ASSERT_TRUE(unmarked.status.ok()) << unmarked.status.error_message();
  EXPECT_EQ(unmarked.report.decision(), "absent");
  pb::GetAssetRequest get;
  get.set_asset_id(e.result.asset_id());
  pb::Asset asset;
  ASSERT_TRUE(Assets(2)->GetAsset(Context(*admin_).get(), get, &asset).ok());
  EXPECT_EQ(asset.external_id(), "one-then-another");
}

TEST_F(ReplicasTest, TwentyConcurrentEmbedsOfOneExternalIdGiveOneAsset) {
  const std::string cloud = SmoothSurfacePly(3000, 47);
  constexpr int kCalls = 20;
  std::vector<EmbedCall> calls(kCalls);
  std::vector<std::thread> threads;
  for (int i = 0; i < kCalls; ++i) {
    threads.emplace_back([&, i] {
      calls[i] = EmbedBytes(*Watermark(i % kReplicas), *pipeline_, cloud, "twenty-at-once");
    });
  }
  for (auto& t : threads) t.join();
  std::set<std::string> ids;
  std::set<std::string> marked;
  for (const EmbedCall& c : calls) {
    ASSERT_TRUE(c.status.ok()) << c.status.error_message();
    ids.insert(c.result.asset_id());
    marked.insert(c.marked);
  }
  EXPECT_EQ(ids.size(), 1u);
  EXPECT_EQ(marked.size(), 1u) << "every repeat must get the stored copy's bytes";
  pb::ListAssetsRequest list;
  list.set_page_size(500);
  pb::ListAssetsResponse resp;
  ASSERT_TRUE(Assets(1)->ListAssets(Context(*admin_).get(), list, &resp).ok());
  int with_id = 0;
  for (const pb::Asset& a : resp.assets()) with_id += a.external_id() == "twenty-at-once";
  EXPECT_EQ(with_id, 1);
}

TEST_F(ReplicasTest, KeyRotationOnOneReplicaIsUsedByTheOthersAtTheirNextCall) {
  pb::RotateKeyRequest rotate;
  rotate.set_name("default");
  pb::KeyVersion version;
  ASSERT_TRUE(Keys(0)->RotateKey(Context(*admin_).get(), rotate, &version).ok());
  for (int r = 1; r < kReplicas; ++r) {
    EmbedCall e = EmbedBytes(*Watermark(r), *pipeline_, SmoothSurfacePly(3000, 60 + r));
    ASSERT_TRUE(e.status.ok()) << e.status.error_message();
    EXPECT_EQ(e.result.key_version(), version.version()) << "replica " << r;
  }
}

// 1,000 calls spread over the replicas and over threads, audited reads and
// writes mixed, then one chain that every replica verifies.
TEST_F(ReplicasTest, AuditChainIsOneChainAfterAThousandMixedCalls) {
  constexpr int kThreads = 6, kPerThread = 167;  // 1,002 calls
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        const int r = (t + i) % kReplicas;
        grpc::Status s;
        switch (i % 3) {
          case 0: {
            pb::CreateTokenRequest req;
            req.set_name("t" + std::to_string(t) + "-" + std::to_string(i));
            req.set_role("legal");
            pb::CreateTokenResponse resp;
            s = Tokens(r)->CreateToken(Context(*admin_).get(), req, &resp);
            break;
          }
          case 1: {
            pb::ListAssetsRequest req;
            req.set_page_size(5);
            pb::ListAssetsResponse resp;
            s = Assets(r)->ListAssets(Context(*admin_).get(), req, &resp);
            break;
          }
          default: {
            pb::ListKeysRequest req;
            pb::ListKeysResponse resp;
            s = Keys(r)->ListKeys(Context(*admin_).get(), req, &resp);
            break;
          }
        }
        if (!s.ok()) {
          ++failures;
          ADD_FAILURE() << "replica " << r << ": " << s.error_message();
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  uint64_t entries = 0;
  for (int r = 0; r < kReplicas; ++r) {
    pb::VerifyAuditLogResponse v = VerifyAudit(r);
    EXPECT_TRUE(v.ok()) << v.problem() << " at " << v.first_bad_seq();
    if (r == 0) entries = v.entries();
    EXPECT_GE(v.entries(), entries);
  }
  EXPECT_GE(entries, uint64_t{kThreads * kPerThread});
}

// A replica killed (SIGKILL) in the middle of an Embed: what the others
// acknowledged stays, the chain verifies, and the client's retry of the
// killed call on another replica makes the asset once.
TEST_F(ReplicasTest, KillingOneReplicaMidEmbedLosesNothingAcknowledged) {
  EmbedCall before = EmbedBytes(*Watermark(0), *pipeline_, SmoothSurfacePly(3000, 71), "before");
  ASSERT_TRUE(before.status.ok()) << before.status.error_message();

  const std::string big = SmoothSurfacePly(30000, 72);
  std::atomic<bool> killed{false};
  std::thread embed([&] {
    pb::EmbedHeader header;
    header.set_name("big.ply");
    header.set_external_id("killed-mid-embed");
    header.set_size_bytes(big.size());
    *header.mutable_params() = testing::SmallWireParams();
    testing::Embed(*Watermark(2), *pipeline_,
                   testing::UploadMessages<pb::EmbedRequest>(header, big), [&] {
                     replicas_[2]->Signal(SIGKILL);
                     killed = true;
                   });
  });
  embed.join();
  ASSERT_TRUE(killed.load()) << "the Embed made no progress before it ended";
  replicas_[2]->Wait();

  VerifyCall v = VerifyBytes(*Watermark(1), *legal_, before.result.asset_id(), before.marked);
  ASSERT_TRUE(v.status.ok()) << v.status.error_message();
  EXPECT_EQ(v.report.decision(), "present");
  EXPECT_TRUE(VerifyAudit(0).ok());

  EmbedCall retry = EmbedBytes(*Watermark(1), *pipeline_, big, "killed-mid-embed");
  ASSERT_TRUE(retry.status.ok()) << retry.status.error_message();
  EmbedCall again = EmbedBytes(*Watermark(0), *pipeline_, big, "killed-mid-embed");
  ASSERT_TRUE(again.status.ok()) << again.status.error_message();
  EXPECT_EQ(again.result.asset_id(), retry.result.asset_id());

  // The killed replica comes back on the same database and blob dir.
  ASSERT_TRUE(replicas_[2]->Start({"--database", *url_})) << replicas_[2]->Log();
  VerifyCall after = VerifyBytes(*Watermark(2), *legal_, retry.result.asset_id(), retry.marked);
  ASSERT_TRUE(after.status.ok()) << after.status.error_message();
  EXPECT_EQ(after.report.decision(), "present");
  EXPECT_TRUE(VerifyAudit(2).ok());
}

// `pointmark-server migrate`: an escrow made and used on SQLite, copied into
// PostgreSQL, serves the same assets to the same tokens, with its chain.
TEST(MigrateTest, AnSqliteEscrowMovesToPostgresAndKeepsServingItsAssets) {
  Result<storage::testing::PostgresServer*> pg = storage::testing::PostgresServer::Shared();
  ASSERT_TRUE(pg.ok()) << pg.status().ToString();
  Result<std::string> url = (*pg)->CreateDatabase((*pg)->UniqueName("migrate"));
  ASSERT_TRUE(url.ok()) << url.status().ToString();
  TempDir dir;
  const std::string data = dir.path() + "/data";
  std::string legal, asset_id, marked;
  {
    ServerProcess sqlite(data);
    const std::string admin = sqlite.Init();
    ASSERT_TRUE(sqlite.Start()) << sqlite.Log();
    std::map<std::string, std::string> tokens;
    for (const char* role : {"pipeline", "legal"}) {
      pb::CreateTokenRequest req;
      req.set_name(role);
      req.set_role(role);
      pb::CreateTokenResponse resp;
      auto stub = pb::TokenService::NewStub(sqlite.channel());
      ASSERT_TRUE(stub->CreateToken(Context(admin).get(), req, &resp).ok());
      tokens[role] = resp.secret();
    }
    legal = tokens["legal"];
    auto watermark = pb::WatermarkService::NewStub(sqlite.channel());
    EmbedCall e = EmbedBytes(*watermark, tokens["pipeline"], SmoothSurfacePly(3000, 90), "moved");
    ASSERT_TRUE(e.status.ok()) << e.status.error_message();
    asset_id = e.result.asset_id();
    marked = e.marked;
    VerifyCall v = VerifyBytes(*watermark, legal, asset_id, marked);
    ASSERT_TRUE(v.status.ok()) << v.status.error_message();
    ASSERT_EQ(v.report.decision(), "present");
    ASSERT_EQ(sqlite.Stop(), 0);
  }
  const std::string migrate = std::string(POINTMARK_SERVER_BIN) + " migrate --from-data-dir " +
                              data + " --database '" + *url + "'";
  std::string out;
  ASSERT_EQ(testing::RunCommand(migrate + " 2>&1", &out), 0) << out;
  EXPECT_NE(out.find("audit chain:"), std::string::npos) << out;
  EXPECT_NE(out.find("assets: 1 rows"), std::string::npos) << out;

  ServerProcess postgres(data);
  ASSERT_TRUE(postgres.Start({"--database", *url})) << postgres.Log();
  auto watermark = pb::WatermarkService::NewStub(postgres.channel());
  VerifyCall v = VerifyBytes(*watermark, legal, asset_id, marked);
  ASSERT_TRUE(v.status.ok()) << v.status.error_message();
  EXPECT_EQ(v.report.decision(), "present");
  pb::ListClaimsRequest list;
  list.set_asset_id(asset_id);
  pb::ListClaimsResponse claims;
  ASSERT_TRUE(pb::ClaimService::NewStub(postgres.channel())
                  ->ListClaims(Context(legal).get(), list, &claims)
                  .ok());
  EXPECT_EQ(claims.claims_size(), 2);  // the one made on SQLite, and this one
  ASSERT_EQ(postgres.Stop(), 0);

  // The database now holds an escrow: a second migrate is refused (exit 1).
  EXPECT_EQ(testing::RunCommand(migrate + " 2>&1", &out), 1) << out;
  EXPECT_NE(out.find("already holds an escrow"), std::string::npos) << out;
}

}  // namespace
}  // namespace pointmark::server
