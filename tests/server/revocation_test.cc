// Token revocation against the real server over loopback (issue 14,
// authorization; docs/reliability.md). The rule: a revoked token gets no new
// work accepted. A call that authenticated before the revocation is refused
// UNAUTHENTICATED at its next step: when its upload ends (before any work
// starts), or, if its work was already queued or running, in the transaction
// that would commit it (no asset, no claim). A call whose commit came first
// finished before the revocation and stands. After revocation the token is
// UNAUTHENTICATED on every RPC, and each refusal is audited under its id.
#include <google/protobuf/descriptor.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "server/roles.h"
#include "server_process.h"
#include "server_test_util.h"
#include "storage/database.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
using testing::Context;
using testing::ServerProcess;
using testing::SmallWireParams;
using testing::SmoothSurfacePly;
using testing::TempDir;

constexpr size_t kChunk = 16 << 10;

bool Answers(const pb::EmbedResponse& r) { return r.has_result(); }
bool Answers(const pb::VerifyResponse& r) { return r.has_report(); }
bool Answers(const pb::IdentifyResponse& r) { return r.has_report(); }

// One upload stream driven step by step: write, read until a given progress
// event, finish. Remembers the progress stages seen and whether the server
// answered (an Embed result, a Verify or Identify report).
template <typename Request, typename Response>
class Upload {
 public:
  using Stream = grpc::ClientReaderWriter<Request, Response>;
  Upload(const std::function<std::unique_ptr<Stream>(grpc::ClientContext*)>& open,
         const std::string& token)
      : context_(Context(token)), stream_(open(context_.get())) {}

  // The header message, then the chunks of bytes[from, to).
  void Send(const Request& header, const std::string& bytes, size_t from, size_t to) {
    if (!header.has_header() || stream_->Write(header)) SendChunks(bytes, from, to);
  }
  void SendChunks(const std::string& bytes, size_t from, size_t to) {
    for (size_t off = from; off < to; off += kChunk) {
      Request chunk;
      chunk.mutable_chunk()->set_data(bytes.substr(off, std::min(kChunk, to - off)));
      if (!stream_->Write(chunk)) return;
    }
  }
  void WritesDone() {
    if (!writes_done_) stream_->WritesDone();
    writes_done_ = true;
  }
  // Reads until a progress event of `stage` with fraction >= `at_least`;
  // false if the stream ended first.
  bool ReadUntil(const std::string& stage, double at_least) {
    Response r;
    while (stream_->Read(&r)) {
      Note(r);
      if (r.has_progress() && r.progress().stage() == stage && r.progress().fraction() >= at_least)
        return true;
    }
    ended_ = true;
    return false;
  }
  grpc::Status Finish() {
    WritesDone();
    Response r;
    while (!ended_ && stream_->Read(&r)) Note(r);
    ended_ = true;
    return stream_->Finish();
  }
  bool answered() const { return answered_; }
  bool saw(const std::string& stage) const { return stages_.count(stage) > 0; }

 private:
  void Note(const Response& r) {
    if (r.has_progress()) stages_.insert(r.progress().stage());
    answered_ = answered_ || Answers(r);
  }
  std::unique_ptr<grpc::ClientContext> context_;
  std::unique_ptr<Stream> stream_;
  bool writes_done_ = false, ended_ = false, answered_ = false;
  std::set<std::string> stages_;
};

using EmbedUpload = Upload<pb::EmbedRequest, pb::EmbedResponse>;
using VerifyUpload = Upload<pb::VerifyRequest, pb::VerifyResponse>;
using IdentifyUpload = Upload<pb::IdentifyRequest, pb::IdentifyResponse>;

pb::EmbedRequest EmbedHeader(const std::string& bytes, bool small_params) {
  pb::EmbedRequest r;
  r.mutable_header()->set_name("cloud.ply");
  r.mutable_header()->set_size_bytes(bytes.size());
  if (small_params) *r.mutable_header()->mutable_params() = SmallWireParams();
  return r;
}

// Calls `method` ("/pkg.Service/Method") with one empty message as `token`,
// whatever its request type (an empty message parses as any proto), and
// returns the status.
grpc::Status CallWithEmptyMessage(const std::shared_ptr<grpc::Channel>& channel,
                                  const std::string& method, const std::string& token) {
  grpc::GenericStub stub(channel);
  auto context = Context(token, 30);
  grpc::CompletionQueue cq;
  auto call = stub.PrepareCall(context.get(), method, &cq);
  void* tag = nullptr;
  bool ok = false;
  auto step = [&](intptr_t want) {
    while (cq.Next(&tag, &ok) && tag != reinterpret_cast<void*>(want)) {
    }
  };
  call->StartCall(reinterpret_cast<void*>(1));
  step(1);
  grpc::Slice empty("", 0);
  grpc::ByteBuffer message(&empty, 1);
  call->Write(message, reinterpret_cast<void*>(2));
  step(2);
  call->WritesDone(reinterpret_cast<void*>(3));
  step(3);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(4));
  step(4);
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
  return status;
}

// One server for the suite, with an asset (and its marked copy) to verify.
class RevocationTest : public ::testing::Test {
 protected:
  struct Token {
    std::string id, secret;
  };

  static void SetUpTestSuite() {
    dir_ = new TempDir();
    server_ = new ServerProcess(dir_->path() + "/data");
    admin_ = server_->Init();
    ASSERT_EQ(admin_.rfind("pmk_", 0), 0u) << admin_;
    ASSERT_TRUE(server_->Start()) << server_->Log();
    const std::string cloud = SmoothSurfacePly(4000);
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer " + admin_);
    auto stream = Watermark()->Embed(&context);
    ASSERT_TRUE(stream->Write(EmbedHeader(cloud, true)));
    pb::EmbedRequest chunk;
    chunk.mutable_chunk()->set_data(cloud);
    ASSERT_TRUE(stream->Write(chunk));
    stream->WritesDone();
    pb::EmbedResponse r;
    while (stream->Read(&r)) {
      if (r.has_result()) asset_ = r.result().asset_id();
      if (r.has_chunk()) marked_ += r.chunk().data();
    }
    ASSERT_TRUE(stream->Finish().ok());
    ASSERT_FALSE(asset_.empty());
    ASSERT_FALSE(marked_.empty());
  }
  static void TearDownTestSuite() {
    delete server_;
    delete dir_;
  }

  static std::unique_ptr<pb::WatermarkService::Stub> Watermark() {
    return pb::WatermarkService::NewStub(server_->channel());
  }
  static std::unique_ptr<pb::TokenService::Stub> Tokens() {
    return pb::TokenService::NewStub(server_->channel());
  }
  static Token Create(const std::string& role) {
    pb::CreateTokenRequest req;
    req.set_role(role);
    pb::CreateTokenResponse resp;
    EXPECT_TRUE(Tokens()->CreateToken(Context(admin_).get(), req, &resp).ok());
    return {resp.token().token_id(), resp.secret()};
  }
  static void Revoke(const Token& token) {
    pb::RevokeTokenRequest req;
    req.set_token_id(token.id);
    pb::Token out;
    grpc::Status s = Tokens()->RevokeToken(Context(admin_).get(), req, &out);
    EXPECT_TRUE(s.ok()) << s.error_message();
  }
  // A COUNT(*) query on the server's database (WAL: readable while it runs).
  static int64_t Count(const std::string& sql) {
    auto db = storage::Database::Open(server_->data_dir() + "/escrow.db");
    EXPECT_TRUE(db.ok()) << db.status().ToString();
    if (!db.ok()) return -1;
    auto n = db->QueryInt64(sql);
    EXPECT_TRUE(n.ok()) << n.status().ToString();
    return n.ok() ? *n : -1;
  }
  // Audit entries of `token` for `rpc` whose result is `result`.
  static int64_t Audited(const Token& token, const std::string& rpc, const std::string& result) {
    return Count("SELECT COUNT(*) FROM audit_log WHERE caller = '" + token.id + "' AND rpc = '" +
                 rpc + "' AND result = '" + result + "'");
  }

  static TempDir* dir_;
  static ServerProcess* server_;
  static std::string admin_, asset_, marked_;
};

TempDir* RevocationTest::dir_ = nullptr;
ServerProcess* RevocationTest::server_ = nullptr;
std::string RevocationTest::admin_, RevocationTest::asset_, RevocationTest::marked_;

// Before the fix, an Embed whose token was revoked half-way through its upload
// was marked and committed: authentication happened once, at the call's start.
TEST_F(RevocationTest, RegressionTokenRevokedDuringItsUploadGetsNoWorkStarted) {
  const Token pipeline = Create("pipeline");
  const std::string cloud = SmoothSurfacePly(4000, 31);
  ASSERT_GT(cloud.size(), 2 * kChunk);
  const int64_t assets = Count("SELECT COUNT(*) FROM assets");

  EmbedUpload embed([](grpc::ClientContext* c) { return Watermark()->Embed(c); }, pipeline.secret);
  embed.Send(EmbedHeader(cloud, true), cloud, 0, kChunk);
  // The server has authenticated the call and read its first chunk.
  ASSERT_TRUE(embed.ReadUntil("upload", 0));
  Revoke(pipeline);
  embed.SendChunks(cloud, kChunk, cloud.size());
  const grpc::Status status = embed.Finish();

  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << status.error_message();
  EXPECT_NE(status.error_message().find("revoked during the upload"), std::string::npos)
      << status.error_message();
  EXPECT_FALSE(embed.answered());
  EXPECT_FALSE(embed.saw("parse")) << "no work may start for a revoked token";
  EXPECT_EQ(Count("SELECT COUNT(*) FROM assets"), assets);
  EXPECT_EQ(Audited(pipeline, "Embed", "UNAUTHENTICATED"), 1);
}

// Before the fix, Embed, Verify and Identify calls whose uploads were accepted
// before the revocation, and which then waited for a worker, committed their
// asset or claim and answered afterwards.
TEST_F(RevocationTest, RegressionTokenRevokedWhileItsWorkWaitsOrRunsCommitsNothing) {
  // Two large embeds hold both worker slots (--workers 2), so the victims'
  // work is queued behind them when their tokens are revoked.
  std::vector<std::unique_ptr<EmbedUpload>> blockers;
  std::vector<std::string> blocker_clouds = {SmoothSurfacePly(30000, 41),
                                             SmoothSurfacePly(30000, 42)};
  for (const std::string& cloud : blocker_clouds) {
    blockers.push_back(std::make_unique<EmbedUpload>(
        [](grpc::ClientContext* c) { return Watermark()->Embed(c); }, admin_));
    blockers.back()->Send(EmbedHeader(cloud, /*small_params=*/false), cloud, 0, cloud.size());
    blockers.back()->WritesDone();
  }
  for (auto& blocker : blockers) ASSERT_TRUE(blocker->ReadUntil("parse", 0));
  const int64_t assets = Count("SELECT COUNT(*) FROM assets");
  const int64_t claims = Count("SELECT COUNT(*) FROM claims");

  const Token pipeline = Create("pipeline"), legal = Create("legal"), legal2 = Create("legal");
  const std::string cloud = SmoothSurfacePly(4000, 32);
  EmbedUpload embed([](grpc::ClientContext* c) { return Watermark()->Embed(c); }, pipeline.secret);
  embed.Send(EmbedHeader(cloud, true), cloud, 0, cloud.size());
  embed.WritesDone();
  pb::VerifyRequest vh;
  vh.mutable_header()->set_asset_id(asset_);
  vh.mutable_header()->set_name("suspect.ply");
  VerifyUpload verify([](grpc::ClientContext* c) { return Watermark()->Verify(c); }, legal.secret);
  verify.Send(vh, marked_, 0, marked_.size());
  verify.WritesDone();
  pb::IdentifyRequest ih;
  ih.mutable_header()->set_name("found.ply");
  IdentifyUpload identify([](grpc::ClientContext* c) { return Watermark()->Identify(c); },
                          legal2.secret);
  identify.Send(ih, marked_, 0, marked_.size());
  identify.WritesDone();
  // "upload" 1: each upload was accepted (its token checked again) and its
  // work waits for a worker.
  ASSERT_TRUE(embed.ReadUntil("upload", 1));
  ASSERT_TRUE(verify.ReadUntil("upload", 1));
  ASSERT_TRUE(identify.ReadUntil("upload", 1));
  Revoke(pipeline);
  Revoke(legal);
  Revoke(legal2);

  for (auto& blocker : blockers) {
    const grpc::Status s = blocker->Finish();
    EXPECT_TRUE(s.ok()) << s.error_message();
  }
  struct Victim {
    std::string rpc;
    const Token* token;
    grpc::Status status;
    bool answered;
  };
  std::vector<Victim> victims;
  victims.push_back({"Embed", &pipeline, embed.Finish(), embed.answered()});
  victims.push_back({"Verify", &legal, verify.Finish(), verify.answered()});
  victims.push_back({"Identify", &legal2, identify.Finish(), identify.answered()});
  for (const Victim& v : victims) {
    EXPECT_EQ(v.status.error_code(), grpc::StatusCode::UNAUTHENTICATED)
        << v.rpc << ": " << v.status.error_message();
    EXPECT_NE(v.status.error_message().find("revoked while the call was running"),
              std::string::npos)
        << v.rpc << ": " << v.status.error_message();
    EXPECT_FALSE(v.answered) << v.rpc;
    EXPECT_EQ(Audited(*v.token, v.rpc, "UNAUTHENTICATED"), 1) << v.rpc;
  }
  EXPECT_EQ(Count("SELECT COUNT(*) FROM assets"), assets + 2) << "the blockers' only";
  EXPECT_EQ(Count("SELECT COUNT(*) FROM claims"), claims);
}

// Every method of every pointmark service, called with a revoked admin token
// (which, valid, could call them all): UNAUTHENTICATED, and each refusal
// audited under the token's id. Before the fix, nothing was audited: a
// refusal was recorded only for an authenticated caller.
TEST_F(RevocationTest, RegressionUseOfARevokedTokenIsRefusedOnEveryRpcAndAudited) {
  const Token admin = Create("admin");
  pb::ListKeysResponse keys;
  ASSERT_TRUE(pb::KeyService::NewStub(server_->channel())
                  ->ListKeys(Context(admin.secret).get(), pb::ListKeysRequest(), &keys)
                  .ok());
  Revoke(admin);

  int methods = 0;
  for (const char* name : {"pointmark.v1.WatermarkService", "pointmark.v1.AssetService",
                           "pointmark.v1.KeyService", "pointmark.v1.ClaimService",
                           "pointmark.v1.TokenService", "pointmark.v1.MaintenanceService"}) {
    const auto* service =
        google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(name);
    ASSERT_NE(service, nullptr) << name;
    for (int m = 0; m < service->method_count(); ++m) {
      ++methods;
      const std::string rpc = service->method(m)->name();
      const grpc::Status s = CallWithEmptyMessage(
          server_->channel(), "/" + service->full_name() + "/" + rpc, admin.secret);
      EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAUTHENTICATED)
          << rpc << ": " << s.error_message();
      // The same answer as an unknown token's: nothing says "revoked".
      EXPECT_EQ(s.error_message(), "invalid or revoked token") << rpc;
      EXPECT_EQ(Audited(admin, rpc, "UNAUTHENTICATED"), 1) << rpc;
    }
  }
  EXPECT_EQ(methods, kRpcCount);  // every RPC of the role table
  // Only the refusals: no call of the revoked token succeeded.
  EXPECT_EQ(Count("SELECT COUNT(*) FROM audit_log WHERE caller = '" + admin.id +
                  "' AND result <> 'UNAUTHENTICATED' AND rpc <> 'ListKeys'"),
            0);
  EXPECT_EQ(server_->Log().find(admin.secret), std::string::npos);
  // The server's log names the token too (it said `caller=-` before).
  EXPECT_NE(server_->Log().find("rpc=Trace caller=" + admin.id + " status=UNAUTHENTICATED"),
            std::string::npos)
      << server_->Log();
}

}  // namespace
}  // namespace pointmark::server
