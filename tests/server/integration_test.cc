// End to end: the real pointmark-server binary on a loopback port, driven by
// gRPC C++ stubs (and the real `pointmark` client where noted).
#include <google/protobuf/descriptor.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iostream>
#include <map>
#include <set>
#include <thread>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "rpc_calls.h"
#include "server_process.h"
#include "server_test_util.h"
#include "storage/crypto.h"
#include "storage/database.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
using testing::Context;
using testing::ServerProcess;
using testing::SmallWireParams;
using testing::SmoothSurfacePly;
using testing::TempDir;

using testing::Embed;
using testing::EmbedBytes;
using testing::EmbedCall;
using testing::Identify;
using testing::IdentifyBytes;
using testing::IdentifyCall;
using testing::kChunk;
using testing::StreamForReport;
using testing::Trace;
using testing::TraceCall;
using testing::UploadMessages;
using testing::Verify;
using testing::VerifyBytes;
using testing::VerifyCall;

// One server for the suite: init, serve, tokens for every role, two assets.
class ServerIntegrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    server_ = new ServerProcess(dir_->path() + "/data");
    admin_ = server_->Init();
    ASSERT_EQ(admin_.rfind("pmk_", 0), 0u) << admin_;
    ASSERT_TRUE(server_->Start({"--max-upload-bytes", "1500000", "--max-points", "50000",
                                "--identify-budget-seconds", "120"}))
        << server_->Log();
    for (const char* role : {"pipeline", "legal", "admin"}) {
      pb::CreateTokenRequest req;
      req.set_role(role);
      pb::CreateTokenResponse resp;
      ASSERT_TRUE(Tokens()->CreateToken(Context(admin_).get(), req, &resp).ok());
      tokens_[role] = resp.secret();
    }
    surface_ = SmoothSurfacePly(4000);
    EmbedCall a = EmbedBytes(*Watermark(), tokens_["pipeline"], surface_, "suite-a");
    ASSERT_TRUE(a.status.ok()) << a.status.error_message();
    asset_a_ = a.result.asset_id();
    marked_a_ = a.marked;
    EmbedCall b = EmbedBytes(*Watermark(), tokens_["pipeline"], SmoothSurfacePly(4000, 21, 0.7));
    ASSERT_TRUE(b.status.ok()) << b.status.error_message();
    asset_b_ = b.result.asset_id();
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
  static std::unique_ptr<pb::AssetService::Stub> Assets() {
    return pb::AssetService::NewStub(server_->channel());
  }
  static std::unique_ptr<pb::KeyService::Stub> Keys() {
    return pb::KeyService::NewStub(server_->channel());
  }
  static std::unique_ptr<pb::ClaimService::Stub> Claims() {
    return pb::ClaimService::NewStub(server_->channel());
  }
  static size_t AssetCount() {
    pb::ListAssetsRequest req;
    req.set_page_size(500);
    pb::ListAssetsResponse resp;
    EXPECT_TRUE(Assets()->ListAssets(Context(admin_).get(), req, &resp).ok());
    return static_cast<size_t>(resp.assets_size());
  }

  static TempDir* dir_;
  static ServerProcess* server_;
  static std::string admin_;
  static std::map<std::string, std::string> tokens_;
  static std::string surface_, marked_a_, asset_a_, asset_b_;
};

TempDir* ServerIntegrationTest::dir_ = nullptr;
ServerProcess* ServerIntegrationTest::server_ = nullptr;
std::string ServerIntegrationTest::admin_;
std::map<std::string, std::string> ServerIntegrationTest::tokens_;
std::string ServerIntegrationTest::surface_, ServerIntegrationTest::marked_a_,
    ServerIntegrationTest::asset_a_, ServerIntegrationTest::asset_b_;

TEST_F(ServerIntegrationTest, EmbedStreamsProgressResultAndTheMarkedCloud) {
  EmbedCall call = EmbedBytes(*Watermark(), tokens_["admin"], SmoothSurfacePly(4000, 5));
  ASSERT_TRUE(call.status.ok()) << call.status.error_message();
  ASSERT_TRUE(call.has_result);
  EXPECT_GT(call.progress_events, 0);
  EXPECT_EQ(call.result.key_name(), "default");
  EXPECT_EQ(call.result.key_version(), 1u);
  EXPECT_EQ(call.result.params().bits(), 16u);
  EXPECT_EQ(call.result.params().strength(), WatermarkParams{}.strength);  // default filled in
  EXPECT_EQ(call.result.points(), 4000u);
  EXPECT_GT(call.result.patches(), 1u);
  EXPECT_GT(call.result.distortion().rms(), 0);
  EXPECT_FALSE(call.result.reused());
  EXPECT_EQ(call.result.format(), "ply");
  EXPECT_EQ(call.marked.size(), call.result.marked_size_bytes());
  EXPECT_EQ(storage::Sha256Hex(call.marked), call.result.marked_sha256());
  auto parsed = CloudFile::Parse(call.marked, CloudFormat::kPly);
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_EQ(parsed->cloud().size(), 4000);
}

TEST_F(ServerIntegrationTest, MarkedIsPresentOtherModelAndWrongAssetAreAbsent) {
  VerifyCall present = VerifyBytes(*Watermark(), tokens_["legal"], asset_a_, marked_a_);
  ASSERT_TRUE(present.status.ok()) << present.status.error_message() << "\n" << server_->Log();
  EXPECT_EQ(present.report.decision(), "present");
  EXPECT_LE(present.report.p_value(), 1e-6);
  EXPECT_TRUE(present.report.eigen_cache_used());
  EXPECT_FALSE(present.report.claim_id().empty());
  EXPECT_EQ(present.report.asset_id(), asset_a_);
  EXPECT_GT(present.report.patches_size(), 1);

  VerifyCall other =
      VerifyBytes(*Watermark(), tokens_["legal"], asset_a_, SmoothSurfacePly(4000, 77, 1.3));
  ASSERT_TRUE(other.status.ok()) << other.status.error_message();
  EXPECT_EQ(other.report.decision(), "absent");
  VerifyCall wrong = VerifyBytes(*Watermark(), tokens_["admin"], asset_b_, marked_a_);
  ASSERT_TRUE(wrong.status.ok()) << wrong.status.error_message();
  EXPECT_EQ(wrong.report.decision(), "absent");

  // The claim is recorded and readable by legal.
  pb::GetClaimRequest req;
  req.set_claim_id(present.report.claim_id());
  pb::Claim claim;
  ASSERT_TRUE(Claims()->GetClaim(Context(tokens_["legal"]).get(), req, &claim).ok());
  EXPECT_EQ(claim.asset_id(), asset_a_);
  EXPECT_EQ(claim.decision(), "present");
  EXPECT_EQ(claim.suspect_name(), "suspect.ply");
  EXPECT_EQ(claim.suspect_sha256(), storage::Sha256Hex(marked_a_));
  EXPECT_FALSE(claim.report_json().empty());
  pb::ListClaimsRequest list;
  list.set_asset_id(asset_a_);
  list.set_decision("present");
  pb::ListClaimsResponse listed;
  ASSERT_TRUE(Claims()->ListClaims(Context(tokens_["legal"]).get(), list, &listed).ok());
  EXPECT_GE(listed.claims_size(), 1);
  for (const auto& c : listed.claims()) EXPECT_EQ(c.decision(), "present");
  EXPECT_EQ(server_->Log().find("recomputing eigenvectors"), std::string::npos);
}

TEST_F(ServerIntegrationTest, SameExternalIdAndBytesIsIdempotent) {
  size_t before = AssetCount();
  EmbedCall again = EmbedBytes(*Watermark(), tokens_["pipeline"], surface_, "suite-a");
  ASSERT_TRUE(again.status.ok()) << again.status.error_message();
  EXPECT_TRUE(again.result.reused());
  EXPECT_EQ(again.result.asset_id(), asset_a_);
  EXPECT_EQ(again.marked, marked_a_);
  EXPECT_EQ(AssetCount(), before);
  EmbedCall clash =
      EmbedBytes(*Watermark(), tokens_["pipeline"], SmoothSurfacePly(4000, 3), "suite-a");
  EXPECT_EQ(clash.status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(AssetCount(), before);
}

TEST_F(ServerIntegrationTest, BadInputOverTheWireIsRefusedAndStoresNothing) {
  const size_t before = AssetCount();
  pb::EmbedHeader header;
  header.set_name("bad.ply");
  *header.mutable_params() = SmallWireParams();
  const std::string good = SmoothSurfacePly(4000, 9);
  struct Case {
    std::string what;
    std::vector<pb::EmbedRequest> messages;
    grpc::StatusCode code;
    std::string message_has;
  };
  std::vector<Case> cases;
  cases.push_back({"no header", UploadMessages<pb::EmbedRequest>(header, good, false),
                   grpc::StatusCode::INVALID_ARGUMENT, "before the header"});
  {
    auto m = UploadMessages<pb::EmbedRequest>(header, good);
    std::rotate(m.begin(), m.begin() + 1, m.end());  // header last: chunks first
    cases.push_back({"chunks before header", m, grpc::StatusCode::INVALID_ARGUMENT, "header"});
  }
  {
    auto m = UploadMessages<pb::EmbedRequest>(header, good);
    *m.emplace_back().mutable_header() = header;
    cases.push_back({"two headers", m, grpc::StatusCode::INVALID_ARGUMENT, "twice"});
  }
  cases.push_back({"header only", {}, grpc::StatusCode::INVALID_ARGUMENT, "empty"});
  *cases.back().messages.emplace_back().mutable_header() = header;
  cases.push_back({"truncated ply",
                   UploadMessages<pb::EmbedRequest>(header, good.substr(0, good.size() - 1000)),
                   grpc::StatusCode::INVALID_ARGUMENT, ""});
  cases.push_back({"huge declared count",
                   UploadMessages<pb::EmbedRequest>(
                       header,
                       "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n"
                       "property float x\nproperty float y\nproperty float z\nend_header\n" +
                           std::string(240, '\1')),
                   grpc::StatusCode::INVALID_ARGUMENT, ""});
  cases.push_back({"nan coordinates",
                   UploadMessages<pb::EmbedRequest>(
                       header,
                       "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                       "property float y\nproperty float z\nend_header\n0 0 0\n1 nan 0\n"),
                   grpc::StatusCode::INVALID_ARGUMENT, ""});
  {
    pb::EmbedHeader declared = header;
    declared.set_size_bytes(2'000'000);
    cases.push_back({"declared size over the limit",
                     UploadMessages<pb::EmbedRequest>(declared, good),
                     grpc::StatusCode::RESOURCE_EXHAUSTED, "1500000"});
  }
  cases.push_back({"upload over the limit",
                   UploadMessages<pb::EmbedRequest>(header, std::string(1'600'000, ' ')),
                   grpc::StatusCode::RESOURCE_EXHAUSTED, "1500000"});
  cases.push_back({"too many points",
                   UploadMessages<pb::EmbedRequest>(header, SmoothSurfacePly(60000)),
                   grpc::StatusCode::RESOURCE_EXHAUSTED, "50000"});
  {
    pb::EmbedHeader bad_params = header;
    bad_params.mutable_params()->set_neighbors(40);
    cases.push_back({"bad params", UploadMessages<pb::EmbedRequest>(bad_params, good),
                     grpc::StatusCode::INVALID_ARGUMENT, ""});
  }
  cases.push_back({"empty message", {pb::EmbedRequest()}, grpc::StatusCode::INVALID_ARGUMENT, ""});

  for (const Case& c : cases) {
    EmbedCall call = Embed(*Watermark(), tokens_["pipeline"], c.messages);
    EXPECT_EQ(call.status.error_code(), c.code) << c.what << ": " << call.status.error_message();
    EXPECT_NE(call.status.error_code(), grpc::StatusCode::UNKNOWN) << c.what;
    EXPECT_NE(call.status.error_message().find(c.message_has), std::string::npos)
        << c.what << ": " << call.status.error_message();
    EXPECT_FALSE(call.has_result) << c.what;
  }
  // Verify's uploads follow the same rules.
  pb::VerifyHeader vh;
  vh.set_asset_id(asset_a_);
  EXPECT_EQ(Verify(*Watermark(), tokens_["legal"],
                   UploadMessages<pb::VerifyRequest>(vh, marked_a_, false))
                .status.error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Verify(*Watermark(), tokens_["legal"],
                   UploadMessages<pb::VerifyRequest>(vh, marked_a_.substr(0, 3000)))
                .status.error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  pb::VerifyHeader unknown;
  unknown.set_asset_id("ast_0000000000000000");
  EXPECT_EQ(
      Verify(*Watermark(), tokens_["legal"], UploadMessages<pb::VerifyRequest>(unknown, marked_a_))
          .status.error_code(),
      grpc::StatusCode::NOT_FOUND);
  pb::VerifyHeader bad_reg = vh;
  bad_reg.set_registration("rigid");
  EXPECT_EQ(
      Verify(*Watermark(), tokens_["legal"], UploadMessages<pb::VerifyRequest>(bad_reg, marked_a_))
          .status.error_code(),
      grpc::StatusCode::INVALID_ARGUMENT);
  // And Identify's: no header, a truncated cloud, top_k over 20, an upload
  // over the server's limit.
  pb::IdentifyHeader ih;
  ih.set_name("found.ply");
  const size_t claims_before = [&] {
    pb::ListClaimsRequest all;
    all.set_page_size(500);
    pb::ListClaimsResponse listed;
    EXPECT_TRUE(Claims()->ListClaims(Context(admin_).get(), all, &listed).ok());
    return static_cast<size_t>(listed.claims_size());
  }();
  EXPECT_EQ(Identify(*Watermark(), tokens_["legal"],
                     UploadMessages<pb::IdentifyRequest>(ih, marked_a_, false))
                .status.error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(Identify(*Watermark(), tokens_["legal"],
                     UploadMessages<pb::IdentifyRequest>(ih, marked_a_.substr(0, 3000)))
                .status.error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  pb::IdentifyHeader too_many = ih;
  too_many.set_top_k(21);
  EXPECT_EQ(Identify(*Watermark(), tokens_["legal"],
                     UploadMessages<pb::IdentifyRequest>(too_many, marked_a_))
                .status.error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  pb::IdentifyHeader huge = ih;
  huge.set_size_bytes(2'000'000);  // over --max-upload-bytes 1500000
  EXPECT_EQ(
      Identify(*Watermark(), tokens_["legal"], UploadMessages<pb::IdentifyRequest>(huge, marked_a_))
          .status.error_code(),
      grpc::StatusCode::RESOURCE_EXHAUSTED);
  pb::ListClaimsRequest all;
  all.set_page_size(500);
  pb::ListClaimsResponse listed;
  ASSERT_TRUE(Claims()->ListClaims(Context(admin_).get(), all, &listed).ok());
  EXPECT_EQ(static_cast<size_t>(listed.claims_size()), claims_before) << "refused: no claim";

  EXPECT_EQ(server_->Health(), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_EQ(AssetCount(), before);
}

// Every RPC x {no token, revoked token, pipeline, legal, admin}.
TEST_F(ServerIntegrationTest, AuthorizationMatrix) {
  // A revoked token, and tokens for RevokeToken cells to revoke.
  pb::CreateTokenRequest create;
  create.set_role("admin");
  pb::CreateTokenResponse revoked;
  ASSERT_TRUE(Tokens()->CreateToken(Context(admin_).get(), create, &revoked).ok());
  pb::RevokeTokenRequest revoke;
  revoke.set_token_id(revoked.token().token_id());
  pb::Token ignored;
  ASSERT_TRUE(Tokens()->RevokeToken(Context(admin_).get(), revoke, &ignored).ok());
  pb::KeyVersion kv;
  pb::CreateKeyRequest mk;
  mk.set_name("matrix");
  ASSERT_TRUE(Keys()->CreateKey(Context(admin_).get(), mk, &kv).ok());
  VerifyCall claim_source = VerifyBytes(*Watermark(), tokens_["legal"], asset_a_, marked_a_);
  ASSERT_TRUE(claim_source.status.ok());
  const std::string claim_id = claim_source.report.claim_id();
  int counter = 0;

  pb::EmbedHeader eh;
  eh.set_name("x.ply");
  pb::VerifyHeader vh;
  vh.set_asset_id(asset_a_);
  pb::IdentifyHeader ih;
  ih.set_name("x.ply");
  const std::string garbage = "this is not a point cloud";

  struct Row {
    std::string rpc;
    std::string allowed;            // roles, from the issue: p = pipeline, l = legal, a = admin
    grpc::StatusCode allowed_code;  // the code an allowed caller gets for this request
    std::function<grpc::Status(const std::string& token)> call;
  };
  std::vector<Row> rows = {
      {"Embed", "pa", grpc::StatusCode::INVALID_ARGUMENT,
       [&](const std::string& t) {
         return Embed(*Watermark(), t, UploadMessages<pb::EmbedRequest>(eh, garbage)).status;
       }},
      {"Verify", "la", grpc::StatusCode::INVALID_ARGUMENT,
       [&](const std::string& t) {
         return Verify(*Watermark(), t, UploadMessages<pb::VerifyRequest>(vh, garbage)).status;
       }},
      {"Identify", "la", grpc::StatusCode::INVALID_ARGUMENT,
       [&](const std::string& t) {
         return Identify(*Watermark(), t, UploadMessages<pb::IdentifyRequest>(ih, garbage)).status;
       }},
      {"Trace", "la", grpc::StatusCode::INVALID_ARGUMENT,
       [&](const std::string& t) {
         return Trace(*Watermark(), t, UploadMessages<pb::TraceRequest>(vh, garbage)).status;
       }},
      {"GetAsset", "pla", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::GetAssetRequest r;
         r.set_asset_id(asset_a_);
         pb::Asset a;
         return Assets()->GetAsset(Context(t).get(), r, &a);
       }},
      {"ListAssets", "pla", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::ListAssetsResponse a;
         return Assets()->ListAssets(Context(t).get(), pb::ListAssetsRequest(), &a);
       }},
      {"CreateKey", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::CreateKeyRequest r;
         r.set_name("k" + std::to_string(++counter));
         pb::KeyVersion v;
         return Keys()->CreateKey(Context(t).get(), r, &v);
       }},
      {"RotateKey", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::RotateKeyRequest r;
         r.set_name("matrix");
         pb::KeyVersion v;
         return Keys()->RotateKey(Context(t).get(), r, &v);
       }},
      {"ListKeys", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::ListKeysResponse v;
         return Keys()->ListKeys(Context(t).get(), pb::ListKeysRequest(), &v);
       }},
      {"SetKeyVersionEnabled", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::SetKeyVersionEnabledRequest r;
         r.set_name("matrix");
         r.set_version(1);
         r.set_enabled(true);
         pb::KeyVersion v;
         return Keys()->SetKeyVersionEnabled(Context(t).get(), r, &v);
       }},
      {"GetClaim", "la", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::GetClaimRequest r;
         r.set_claim_id(claim_id);
         pb::Claim c;
         return Claims()->GetClaim(Context(t).get(), r, &c);
       }},
      {"ListClaims", "la", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::ListClaimsResponse c;
         return Claims()->ListClaims(Context(t).get(), pb::ListClaimsRequest(), &c);
       }},
      {"GetClaimReport", "la", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::GetClaimReportRequest r;
         r.set_claim_id(claim_id);
         pb::ClaimReport c;
         return Claims()->GetClaimReport(Context(t).get(), r, &c);
       }},
      {"ListEvidenceKeys", "la", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::ListEvidenceKeysResponse v;
         return Claims()->ListEvidenceKeys(Context(t).get(), pb::ListEvidenceKeysRequest(), &v);
       }},
      {"RotateEvidenceKey", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::EvidenceKey v;
         return Keys()->RotateEvidenceKey(Context(t).get(), pb::RotateEvidenceKeyRequest(), &v);
       }},
      {"VerifyAuditLog", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::VerifyAuditLogResponse v;
         return Claims()->VerifyAuditLog(Context(t).get(), pb::VerifyAuditLogRequest(), &v);
       }},
      {"CreateToken", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::CreateTokenRequest r;
         r.set_role("legal");
         pb::CreateTokenResponse v;
         return Tokens()->CreateToken(Context(t).get(), r, &v);
       }},
      {"ListTokens", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::ListTokensResponse v;
         return Tokens()->ListTokens(Context(t).get(), pb::ListTokensRequest(), &v);
       }},
      {"RevokeToken", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         // A fresh victim each time, created by the suite's admin.
         pb::CreateTokenRequest r;
         r.set_role("pipeline");
         pb::CreateTokenResponse victim;
         EXPECT_TRUE(Tokens()->CreateToken(Context(admin_).get(), r, &victim).ok());
         pb::RevokeTokenRequest rv;
         rv.set_token_id(victim.token().token_id());
         pb::Token out;
         return Tokens()->RevokeToken(Context(t).get(), rv, &out);
       }},
      {"CollectGarbage", "a", grpc::StatusCode::OK,
       [&](const std::string& t) {
         pb::CollectGarbageResponse v;
         return pb::MaintenanceService::NewStub(server_->channel())
             ->CollectGarbage(Context(t).get(), pb::CollectGarbageRequest(), &v);
       }},
  };

  // The matrix covers every method of every pointmark service.
  std::set<std::string> covered;
  for (const Row& row : rows) covered.insert(row.rpc);
  size_t methods = 0;
  for (const char* name : {"pointmark.v1.WatermarkService", "pointmark.v1.AssetService",
                           "pointmark.v1.KeyService", "pointmark.v1.ClaimService",
                           "pointmark.v1.TokenService", "pointmark.v1.MaintenanceService"}) {
    const auto* service =
        google::protobuf::DescriptorPool::generated_pool()->FindServiceByName(name);
    ASSERT_NE(service, nullptr) << name;
    for (int m = 0; m < service->method_count(); ++m) {
      ++methods;
      EXPECT_TRUE(covered.count(service->method(m)->name())) << service->method(m)->full_name();
    }
  }
  EXPECT_EQ(rows.size(), methods);

  struct Caller {
    std::string name;
    std::string token;
    char role;  // 0 for the unauthenticated ones
  };
  std::vector<Caller> callers = {{"no token", "", 0},
                                 {"revoked", revoked.secret(), 0},
                                 {"pipeline", tokens_["pipeline"], 'p'},
                                 {"legal", tokens_["legal"], 'l'},
                                 {"admin", tokens_["admin"], 'a'}};
  for (const Row& row : rows) {
    for (const Caller& caller : callers) {
      grpc::StatusCode want = caller.role == 0 ? grpc::StatusCode::UNAUTHENTICATED
                              : row.allowed.find(caller.role) != std::string::npos
                                  ? row.allowed_code
                                  : grpc::StatusCode::PERMISSION_DENIED;
      grpc::Status got = row.call(caller.token);
      EXPECT_EQ(got.error_code(), want)
          << row.rpc << " as " << caller.name << ": " << got.error_message();
    }
  }
  // Secrets never reach the log.
  const std::string log = server_->Log();
  for (const auto& [role, secret] : tokens_) EXPECT_EQ(log.find(secret), std::string::npos) << role;
  EXPECT_EQ(log.find(admin_), std::string::npos);
  EXPECT_EQ(log.find(revoked.secret()), std::string::npos);
  EXPECT_NE(log.find("rpc=GetAsset caller=tok_"), std::string::npos);
}

TEST_F(ServerIntegrationTest, ReflectionListsTheServicesWithoutAToken) {
  // grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo, hand-encoded:
  // request field 7 (list_services) = "".
  grpc::GenericStub stub(server_->channel());
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::CompletionQueue cq;
  auto call =
      stub.PrepareCall(&ctx, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag = nullptr;
  bool ok = false;
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  const char request[] = {0x3a, 0x00};
  grpc::Slice slice(request, sizeof request);
  grpc::ByteBuffer out(&slice, 1);
  call->Write(out, reinterpret_cast<void*>(2));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  grpc::ByteBuffer in;
  call->Read(&in, reinterpret_cast<void*>(3));
  ASSERT_TRUE(cq.Next(&tag, &ok) && ok);
  std::vector<grpc::Slice> slices;
  ASSERT_TRUE(in.Dump(&slices).ok());
  std::string text;
  for (const auto& s : slices) text.append(reinterpret_cast<const char*>(s.begin()), s.size());
  EXPECT_NE(text.find("pointmark.v1.WatermarkService"), std::string::npos);
  EXPECT_NE(text.find("grpc.health.v1.Health"), std::string::npos);
  call->WritesDone(reinterpret_cast<void*>(4));
  cq.Next(&tag, &ok);
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(5));
  while (cq.Next(&tag, &ok) && tag != reinterpret_cast<void*>(5)) {
  }
  cq.Shutdown();
  while (cq.Next(&tag, &ok)) {
  }
}

// The real `pointmark` client against the real server.
TEST_F(ServerIntegrationTest, ClientBinaryEmbedsVerifiesAndCreatesTokens) {
  const std::string client = POINTMARK_CLIENT_BIN;
  if (!std::filesystem::exists(client)) GTEST_SKIP() << "no client binary at " << client;
  const std::string dir = dir_->path();
  ASSERT_TRUE(WriteStringToFile(dir + "/cli.ply", SmoothSurfacePly(4000, 41)).ok());
  ASSERT_TRUE(WriteStringToFile(dir + "/other.ply", SmoothSurfacePly(4000, 42, 2.0)).ok());
  auto run = [&](const std::string& token, const std::string& args, std::string* out) {
    return testing::RunCommand(client + " --server " + server_->address() + " --token " + token +
                                   " " + args + " 2>/dev/null",
                               out);
  };
  std::string out;
  ASSERT_EQ(run(tokens_["pipeline"],
                "embed " + dir + "/cli.ply --out " + dir +
                    "/cli-marked.ply --external-id cli-1 "
                    "--bits 16 --chip-rate 3 --freq-usage 10 --json",
                &out),
            0)
      << out;
  nlohmann::json embedded = nlohmann::json::parse(out, nullptr, false);
  ASSERT_TRUE(embedded.is_object()) << out;
  const std::string asset = embedded.value("asset_id", "");
  ASSERT_EQ(asset.rfind("ast_", 0), 0u) << out;
  EXPECT_TRUE(std::filesystem::exists(dir + "/cli-marked.ply"));

  EXPECT_EQ(
      run(tokens_["legal"], "verify " + dir + "/cli-marked.ply --asset " + asset + " --json", &out),
      0)
      << out;
  EXPECT_EQ(
      run(tokens_["legal"], "verify " + dir + "/other.ply --asset " + asset + " --json", &out), 1)
      << out;
  // Idempotent through the client too.
  ASSERT_EQ(run(tokens_["pipeline"],
                "embed " + dir + "/cli.ply --out " + dir +
                    "/cli-again.ply --external-id cli-1 "
                    "--bits 16 --chip-rate 3 --freq-usage 10 --json",
                &out),
            0)
      << out;
  nlohmann::json again = nlohmann::json::parse(out, nullptr, false);
  EXPECT_EQ(again.value("asset_id", ""), asset);
  EXPECT_EQ(testing::ReadWholeFile(dir + "/cli-again.ply"),
            testing::ReadWholeFile(dir + "/cli-marked.ply"));

  ASSERT_EQ(run(admin_, "tokens create --role legal", &out), 0) << out;
  const std::string fresh = testing::LastLine(out);
  ASSERT_EQ(fresh.rfind("pmk_", 0), 0u) << out;
  pb::ListClaimsResponse claims;
  EXPECT_TRUE(Claims()->ListClaims(Context(fresh).get(), pb::ListClaimsRequest(), &claims).ok());
  EXPECT_EQ(run(admin_, "keys list", &out), 0) << out;
  EXPECT_NE(out.find("default"), std::string::npos) << out;
  EXPECT_NE(run(tokens_["pipeline"], "keys list", &out), 0);  // PERMISSION_DENIED
}

// Identify over the wire, through the stub and the real client: among the
// suite's assets and three distinct shapes embedded here, a cropped and moved
// marked copy is traced to its asset with one claim; the pipeline role may
// not call it; an unrelated cloud is absent (client exit 1).
TEST_F(ServerIntegrationTest, IdentifyTracesACroppedMovedCopyToItsAsset) {
  std::vector<std::string> ids, marked;
  for (uint32_t seed : {201u, 202u, 203u}) {
    EmbedCall e = EmbedBytes(*Watermark(), tokens_["pipeline"], testing::BumpyBlobPly(5000, seed));
    ASSERT_TRUE(e.status.ok()) << e.status.error_message();
    ids.push_back(e.result.asset_id());
    marked.push_back(e.marked);
  }
  const std::string suspect = testing::CroppedAndMovedPly(marked[1], 0.6, 7);
  IdentifyCall refused = IdentifyBytes(*Watermark(), tokens_["pipeline"], suspect);
  EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::PERMISSION_DENIED);

  const auto start = std::chrono::steady_clock::now();
  IdentifyCall found = IdentifyBytes(*Watermark(), tokens_["legal"], suspect);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(found.status.ok()) << found.status.error_message() << "\n" << server_->Log();
  std::cout << "[ measure  ] Identify over gRPC among " << found.report.assets_considered()
            << " assets: " << seconds << " s\n";
  EXPECT_EQ(found.report.decision(), "present");
  EXPECT_GE(found.report.assets_considered(), 5u);  // the suite's two and these three at least
  ASSERT_GE(found.report.candidates_size(), 1);
  EXPECT_EQ(found.report.candidates(0).asset_id(), ids[1]);
  EXPECT_EQ(found.report.candidates(0).decision(), "present");
  EXPECT_LE(found.report.candidates(0).p_value(), 1e-6);
  for (int i = 1; i < found.report.candidates_size(); ++i) {
    EXPECT_EQ(found.report.candidates(i).decision(), "absent") << i;
  }
  ASSERT_FALSE(found.report.claim_id().empty());
  pb::GetClaimRequest get;
  get.set_claim_id(found.report.claim_id());
  pb::Claim claim;
  ASSERT_TRUE(Claims()->GetClaim(Context(tokens_["legal"]).get(), get, &claim).ok());
  EXPECT_EQ(claim.asset_id(), ids[1]);
  EXPECT_EQ(claim.decision(), "present");
  EXPECT_EQ(claim.suspect_name(), "found.ply");
  nlohmann::json report = nlohmann::json::parse(claim.report_json(), nullptr, false);
  ASSERT_TRUE(report.is_object()) << claim.report_json();
  EXPECT_EQ(report.value("kind", ""), "identify");
  EXPECT_NE(server_->Log().find("rpc=Identify caller=tok_"), std::string::npos);

  const std::string client = POINTMARK_CLIENT_BIN;
  if (!std::filesystem::exists(client)) GTEST_SKIP() << "no client binary at " << client;
  const std::string dir = dir_->path();
  ASSERT_TRUE(WriteStringToFile(dir + "/found.ply", suspect).ok());
  ASSERT_TRUE(WriteStringToFile(dir + "/never.ply", testing::CroppedAndMovedPly(
                                                        testing::BumpyBlobPly(5000, 999), 0.8, 3))
                  .ok());
  auto run = [&](const std::string& args, std::string* out) {
    return testing::RunCommand(client + " --server " + server_->address() + " --token " +
                                   tokens_["legal"] + " " + args + " 2>/dev/null",
                               out);
  };
  std::string out;
  ASSERT_EQ(run("identify " + dir + "/found.ply --top 2 --json", &out), 0) << out;
  nlohmann::json printed = nlohmann::json::parse(out, nullptr, false);
  ASSERT_TRUE(printed.is_object()) << out;
  EXPECT_EQ(printed.value("decision", ""), "present");
  ASSERT_TRUE(printed["candidates"].is_array()) << out;
  ASSERT_GE(printed["candidates"].size(), 1u) << out;
  EXPECT_LE(printed["candidates"].size(), 2u) << out;
  for (const char* key : {"asset_id", "name", "decision", "p_value"}) {
    EXPECT_TRUE(printed["candidates"][0].contains(key)) << key << "\n" << out;
  }
  EXPECT_EQ(printed["candidates"][0].value("asset_id", ""), ids[1]);
  EXPECT_EQ(printed.value("claim_id", "").rfind("clm_", 0), 0u) << out;

  EXPECT_EQ(run("identify " + dir + "/never.ply --top 2", &out), 1) << out;
  EXPECT_NE(out.find("decision:      absent"), std::string::npos) << out;
  EXPECT_EQ(run("identify " + dir + "/never.ply --top 21", &out), 2) << out;  // usage
}

// Issue 12 over the wire: one cloud embedded for three recipients gives three
// distinct copies; `pointmark trace` names the leaker's copy alone, whichever
// copy it is given, with one claim; a retry of an external id for another
// recipient is ALREADY_EXISTS; a recipient with a control character is
// INVALID_ARGUMENT.
TEST_F(ServerIntegrationTest, TraceNamesTheRecipientWhoseCopyLeaked) {
  const std::string original = SmoothSurfacePly(4000, 77);
  std::vector<std::string> ids, marked;
  for (const char* recipient : {"alice", "bob", "carol"}) {
    pb::EmbedHeader header;
    header.set_name("model.ply");
    header.set_recipient(recipient);
    header.set_external_id(std::string("model-for-") + recipient);
    header.set_size_bytes(original.size());
    *header.mutable_params() = SmallWireParams();
    EmbedCall e = Embed(*Watermark(), tokens_["pipeline"],
                        UploadMessages<pb::EmbedRequest>(header, original));
    ASSERT_TRUE(e.status.ok()) << e.status.error_message();
    ids.push_back(e.result.asset_id());
    marked.push_back(e.marked);
    if (ids.size() > 1) {  // a further copy reuses an earlier one's bases (the newest)
      EXPECT_EQ(e.result.source_copy_id(), ids[ids.size() - 2]);
    }
  }
  EXPECT_NE(marked[0], marked[1]);
  EXPECT_NE(marked[1], marked[2]);

  pb::EmbedHeader retry;
  retry.set_name("model.ply");
  retry.set_recipient("mallory");
  retry.set_external_id("model-for-bob");
  *retry.mutable_params() = SmallWireParams();
  EmbedCall refused =
      Embed(*Watermark(), tokens_["pipeline"], UploadMessages<pb::EmbedRequest>(retry, original));
  EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_NE(refused.status.error_message().find("recipient 'bob'"), std::string::npos)
      << refused.status.error_message();
  retry.set_external_id("model-for-mallory");
  retry.set_recipient("mallory\r\n");
  EmbedCall bad =
      Embed(*Watermark(), tokens_["pipeline"], UploadMessages<pb::EmbedRequest>(retry, original));
  EXPECT_EQ(bad.status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);

  pb::VerifyHeader header;
  header.set_asset_id(ids[2]);
  header.set_name("leak.ply");
  TraceCall traced =
      Trace(*Watermark(), tokens_["legal"], UploadMessages<pb::TraceRequest>(header, marked[1]));
  ASSERT_TRUE(traced.status.ok()) << traced.status.error_message() << "\n" << server_->Log();
  EXPECT_EQ(traced.report.decision(), "present");
  EXPECT_EQ(traced.report.copies_tested(), 3u);
  ASSERT_EQ(traced.report.copies_size(), 3);
  EXPECT_EQ(traced.report.copies(0).asset_id(), ids[1]);
  EXPECT_EQ(traced.report.copies(0).recipient(), "bob");
  EXPECT_EQ(traced.report.copies(0).decision(), "present");
  EXPECT_EQ(traced.report.copies(1).decision(), "absent");
  EXPECT_EQ(traced.report.copies(2).decision(), "absent");
  pb::GetClaimRequest get;
  get.set_claim_id(traced.report.claim_id());
  pb::Claim claim;
  ASSERT_TRUE(Claims()->GetClaim(Context(tokens_["legal"]).get(), get, &claim).ok());
  EXPECT_EQ(claim.asset_id(), ids[1]);
  EXPECT_NE(server_->Log().find("rpc=Trace caller=tok_"), std::string::npos);
  EXPECT_EQ(
      Trace(*Watermark(), tokens_["pipeline"], UploadMessages<pb::TraceRequest>(header, marked[1]))
          .status.error_code(),
      grpc::StatusCode::PERMISSION_DENIED);

  const std::string client = POINTMARK_CLIENT_BIN;
  if (!std::filesystem::exists(client)) GTEST_SKIP() << "no client binary at " << client;
  const std::string dir = dir_->path();
  ASSERT_TRUE(WriteStringToFile(dir + "/leak.ply", marked[2]).ok());
  ASSERT_TRUE(WriteStringToFile(dir + "/unmarked.ply", original).ok());
  auto run = [&](const std::string& args, std::string* out) {
    return testing::RunCommand(client + " --server " + server_->address() + " --token " +
                                   tokens_["legal"] + " " + args + " 2>/dev/null",
                               out);
  };
  std::string out;
  ASSERT_EQ(run("--json trace " + dir + "/leak.ply --asset " + ids[0], &out), 0) << out;
  nlohmann::json printed = nlohmann::json::parse(out, nullptr, false);
  ASSERT_TRUE(printed.is_object()) << out;
  EXPECT_EQ(printed.value("source", ""), storage::Sha256Hex(original));
  EXPECT_EQ(printed.value("claim_id", "").rfind("clm_", 0), 0u) << out;
  ASSERT_EQ(printed["copies"].size(), 3u) << out;
  for (const char* key : {"asset_id", "recipient", "decision", "p_value"}) {
    EXPECT_TRUE(printed["copies"][0].contains(key)) << key << "\n" << out;
  }
  EXPECT_EQ(printed["copies"][0].value("recipient", ""), "carol");
  EXPECT_EQ(run("trace " + dir + "/unmarked.ply --asset " + ids[0], &out), 1) << out;
  EXPECT_NE(out.find("decision:      absent (0 of 3 copies present"), std::string::npos) << out;
  EXPECT_EQ(run("trace " + dir + "/leak.ply --asset ast_0000000000000000", &out), 6) << out;
}

// Key rotation and disabling, on a key of this test's own: the default key,
// which the other tests embed with, stays at version 1 in any test order.
TEST_F(ServerIntegrationTest, RotatedKeyEmbedsAndBothVersionsVerifyUntilDisabled) {
  pb::CreateKeyRequest create;
  create.set_name("rotation");
  pb::KeyVersion v1;
  ASSERT_TRUE(Keys()->CreateKey(Context(admin_).get(), create, &v1).ok());
  auto embed_with_rotation_key = [&](const std::string& bytes) {
    pb::EmbedHeader header;
    header.set_name("cloud.ply");
    header.set_size_bytes(bytes.size());
    header.set_key_name("rotation");
    *header.mutable_params() = SmallWireParams();
    return Embed(*Watermark(), tokens_["pipeline"],
                 UploadMessages<pb::EmbedRequest>(header, bytes));
  };
  EmbedCall old = embed_with_rotation_key(SmoothSurfacePly(4000, 33));
  ASSERT_TRUE(old.status.ok()) << old.status.error_message();
  EXPECT_EQ(old.result.key_version(), 1u);

  pb::RotateKeyRequest rotate;
  rotate.set_name("rotation");
  pb::KeyVersion v2;
  ASSERT_TRUE(Keys()->RotateKey(Context(admin_).get(), rotate, &v2).ok());
  EXPECT_EQ(v2.version(), 2u);
  EXPECT_TRUE(v2.primary());

  EmbedCall fresh = embed_with_rotation_key(SmoothSurfacePly(4000, 31));
  ASSERT_TRUE(fresh.status.ok()) << fresh.status.error_message();
  EXPECT_EQ(fresh.result.key_version(), 2u);
  EXPECT_EQ(VerifyBytes(*Watermark(), tokens_["legal"], fresh.result.asset_id(), fresh.marked)
                .report.decision(),
            "present");
  const std::string& asset_v1 = old.result.asset_id();
  EXPECT_EQ(VerifyBytes(*Watermark(), tokens_["legal"], asset_v1, old.marked).report.decision(),
            "present");

  pb::SetKeyVersionEnabledRequest disable;
  disable.set_name("rotation");
  disable.set_version(1);
  disable.set_enabled(false);
  ASSERT_TRUE(Keys()->SetKeyVersionEnabled(Context(admin_).get(), disable, &v1).ok());
  EXPECT_FALSE(v1.enabled());
  VerifyCall refused = VerifyBytes(*Watermark(), tokens_["legal"], asset_v1, old.marked);
  EXPECT_EQ(refused.status.error_code(), grpc::StatusCode::FAILED_PRECONDITION)
      << refused.status.error_message();
  // The primary cannot be disabled, so Embed always has a usable key.
  pb::SetKeyVersionEnabledRequest disable_primary = disable;
  disable_primary.set_version(2);
  EXPECT_EQ(Keys()->SetKeyVersionEnabled(Context(admin_).get(), disable_primary, &v1).error_code(),
            grpc::StatusCode::FAILED_PRECONDITION);

  disable.set_enabled(true);
  ASSERT_TRUE(Keys()->SetKeyVersionEnabled(Context(admin_).get(), disable, &v1).ok());
  EXPECT_EQ(VerifyBytes(*Watermark(), tokens_["legal"], asset_v1, old.marked).report.decision(),
            "present");

  pb::ListKeysRequest list;
  list.set_name("rotation");
  pb::ListKeysResponse keys;
  ASSERT_TRUE(Keys()->ListKeys(Context(admin_).get(), list, &keys).ok());
  ASSERT_EQ(keys.versions_size(), 2);
  EXPECT_FALSE(keys.versions(0).primary());
  EXPECT_TRUE(keys.versions(1).primary());
}

// Restart from the escrow: Verify uses the eigenvector cache (no eigen
// solve in the new log), and the audit chain is intact.
TEST_F(ServerIntegrationTest, RestartVerifiesFromTheEscrowCacheAndAuditIsIntact) {
  EXPECT_EQ(server_->Stop(), 0);
  ASSERT_TRUE(server_->Start({"--max-upload-bytes", "1500000", "--max-points", "50000",
                              "--identify-budget-seconds", "120"}))
      << server_->Log();
  VerifyCall v = VerifyBytes(*Watermark(), tokens_["legal"], asset_a_, marked_a_);
  ASSERT_TRUE(v.status.ok()) << v.status.error_message();
  EXPECT_EQ(v.report.decision(), "present");
  EXPECT_TRUE(v.report.eigen_cache_used());
  EXPECT_TRUE(v.report.notes().empty());
  EXPECT_EQ(server_->Log().find("recomputing eigenvectors"), std::string::npos) << server_->Log();

  pb::VerifyAuditLogResponse audit;
  ASSERT_TRUE(
      Claims()->VerifyAuditLog(Context(admin_).get(), pb::VerifyAuditLogRequest(), &audit).ok());
  EXPECT_TRUE(audit.ok()) << audit.problem();
  // At least: init (2), three CreateToken, two Embed, this Verify.
  EXPECT_GE(audit.entries(), 8u);
}

// A server of its own: tampering with the database while it is stopped is
// found by VerifyAuditLog after a restart; SIGTERM with a call in flight lets
// the call finish and exits 0.
TEST(ServerLifecycleTest, TamperingIsDetectedAndShutdownIsGraceful) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(server.Start()) << server.Log();
  // Issue 14, finding 5: nothing disabled core dumps of a process holding keys.
  const std::string limits =
      testing::ReadWholeFile("/proc/" + std::to_string(server.pid()) + "/limits");
  const size_t core = limits.find("Max core file size");
  ASSERT_NE(core, std::string::npos) << limits;
  std::istringstream fields(limits.substr(core + std::strlen("Max core file size")));
  std::string soft, hard;
  fields >> soft >> hard;
  EXPECT_EQ(soft, "0") << limits;
  EXPECT_EQ(hard, "0") << limits;
  auto keys = pb::KeyService::NewStub(server.channel());
  pb::ListKeysResponse listed;
  ASSERT_TRUE(keys->ListKeys(Context(admin).get(), pb::ListKeysRequest(), &listed).ok());
  ASSERT_EQ(listed.versions_size(), 1);
  EXPECT_EQ(listed.versions(0).name(), "default");
  auto claims = pb::ClaimService::NewStub(server.channel());
  pb::VerifyAuditLogResponse audit;
  ASSERT_TRUE(claims->VerifyAuditLog(Context(admin).get(), {}, &audit).ok());
  EXPECT_TRUE(audit.ok());
  EXPECT_EQ(server.Stop(), 0);

  {
    auto db = storage::Database::Open(dir.path() + "/data/escrow.db");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    ASSERT_TRUE(db->Exec("UPDATE audit_log SET object = 'forged' WHERE seq = 2").ok());
  }
  ASSERT_TRUE(server.Start({"--shutdown-grace-seconds", "300"})) << server.Log();
  claims = pb::ClaimService::NewStub(server.channel());
  ASSERT_TRUE(claims->VerifyAuditLog(Context(admin).get(), {}, &audit).ok());
  EXPECT_FALSE(audit.ok());
  EXPECT_EQ(audit.first_bad_seq(), 2u);
  EXPECT_FALSE(audit.problem().empty());

  // Graceful shutdown with an Embed in flight.
  auto watermark = pb::WatermarkService::NewStub(server.channel());
  pb::EmbedHeader header;
  header.set_name("bunny.ply");
  auto bunny = ReadFileToString(testing::FixturePath("bunny.ply"));
  ASSERT_TRUE(bunny.ok());
  grpc::Status during_drain;
  using Health = grpc::health::v1::HealthCheckResponse;
  Health::ServingStatus health_during_drain = Health::UNKNOWN;
  Health::ServingStatus service_health_during_drain = Health::UNKNOWN;
  EmbedCall call = Embed(*watermark, admin, UploadMessages<pb::EmbedRequest>(header, *bunny), [&] {
    server.Signal(SIGTERM);
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (server.Log().find("received signal") == std::string::npos &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    // The Embed still runs, so the server drains: health says so, for the
    // server and for each service by name, and a new call is refused.
    health_during_drain = server.Health();
    service_health_during_drain = server.Health("pointmark.v1.WatermarkService");
    pb::ListKeysResponse ignored;
    during_drain = pb::KeyService::NewStub(server.channel())
                       ->ListKeys(Context(admin).get(), pb::ListKeysRequest(), &ignored);
  });
  EXPECT_EQ(health_during_drain, Health::NOT_SERVING);
  EXPECT_EQ(service_health_during_drain, Health::NOT_SERVING);
  EXPECT_EQ(during_drain.error_code(), grpc::StatusCode::UNAVAILABLE)
      << during_drain.error_message();
  EXPECT_NE(during_drain.error_message().find("shutting down"), std::string::npos)
      << during_drain.error_message();
  EXPECT_TRUE(call.status.ok()) << call.status.error_message();
  EXPECT_EQ(call.marked.size(), call.result.marked_size_bytes());
  EXPECT_TRUE(call.has_result);
  EXPECT_EQ(call.result.points(), 34835u);
  EXPECT_EQ(server.Wait(), 0) << server.Log();
  // The signal arrived while the Embed ran, and the Embed still finished.
  const std::string log = server.Log();
  size_t signal_at = log.find("received signal");
  size_t embed_at = log.find("rpc=Embed");
  ASSERT_NE(signal_at, std::string::npos) << log;
  ASSERT_NE(embed_at, std::string::npos) << log;
  EXPECT_LT(signal_at, embed_at) << log;
  EXPECT_NE(log.find("rpc=Embed caller=tok_"), std::string::npos);
  EXPECT_NE(server.Log().find("NOT_SERVING"), std::string::npos);
  std::string master = testing::ReadWholeFile(dir.path() + "/data.master.key");
  while (!master.empty() && master.back() == '\n') master.pop_back();
  ASSERT_EQ(master.size(), 64u);
  EXPECT_EQ(server.Log().find(master), std::string::npos);
  EXPECT_EQ(server.Log().find(admin), std::string::npos);
}

// Issue 14, finding 2: uploads were buffered with no global bound, so the
// defaults allowed 32 streams x 256 MiB = 8 GiB. A stream now reserves its
// declared size in the server's upload budget before any data is kept.
TEST(ServerLimitsTest, RegressionUploadsBeyondTheMemoryBudgetAreRefused) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(server.Start({"--max-upload-bytes", "2000000", "--upload-budget-bytes", "3000000"}))
      << server.Log();
  auto stub = pb::WatermarkService::NewStub(server.channel());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("big.ply");
  header.mutable_header()->set_size_bytes(2'000'000);
  pb::EmbedRequest chunk;
  chunk.mutable_chunk()->set_data(std::string(100'000, 'x'));

  // A: holds 2 MB of the 3 MB budget while it uploads.
  auto a_ctx = Context(admin);
  auto a = stub->Embed(a_ctx.get());
  ASSERT_TRUE(a->Write(header));
  ASSERT_TRUE(a->Write(chunk));
  // Regression (flaky under ASan): B's header could reach the server before
  // A's, so B reserved first. A's first progress event comes after the
  // server took A's reservation (at the header) and kept its chunk.
  pb::EmbedResponse a_progress;
  ASSERT_TRUE(a->Read(&a_progress));
  ASSERT_TRUE(a_progress.has_progress());
  // B: its declared 2 MB do not fit beside A's.
  const auto refused_within = [&](const std::string& what) {
    auto ctx = Context(admin);
    auto b = stub->Embed(ctx.get());
    (void)b->Write(header);
    (void)b->Write(chunk);
    b->WritesDone();
    pb::EmbedResponse ignored;
    while (b->Read(&ignored)) {
    }
    const grpc::Status s = b->Finish();
    SCOPED_TRACE(what);
    return s;
  };
  grpc::Status b = refused_within("beside A");
  EXPECT_EQ(b.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << b.error_message();
  EXPECT_NE(b.error_message().find("upload memory budget"), std::string::npos) << b.error_message();
  // A ends; its reservation returns to the budget, and the same stream now
  // gets past the budget to the next rule (fewer bytes than declared).
  a_ctx->TryCancel();
  (void)a->Finish();
  grpc::Status c = grpc::Status::OK;
  for (int attempt = 0; attempt < 50; ++attempt) {  // A's handler may still be unwinding
    c = refused_within("after A");
    if (c.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(c.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.error_message();
  EXPECT_EQ(server.Stop(), 0);
}

// Whether `text` appears in the server's log within 10 s: a log line and the
// client's view of the same event race.
bool WaitForLog(ServerProcess& server, const std::string& text) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (server.Log().find(text) == std::string::npos) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return true;
}

// Issue 14, finding 2: a client that opened an upload and then sent nothing
// held its stream slot and budget forever, and a call could run as long as
// its client's deadline allowed (or forever without one).
TEST(ServerLimitsTest, RegressionIdleUploadsAndOverlongCallsAreCancelled) {
  TempDir dir;
  ServerProcess server(dir.path() + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(server.Start({"--upload-idle-seconds", "2", "--max-call-seconds", "6"}))
      << server.Log();
  auto stub = pb::WatermarkService::NewStub(server.channel());
  pb::EmbedRequest header;
  header.mutable_header()->set_name("slow.ply");
  pb::EmbedRequest chunk;
  chunk.mutable_chunk()->set_data("ply\n");
  const auto started = std::chrono::steady_clock::now();

  // Idle: a header, then silence. The client's own deadline is 120 s.
  auto idle_ctx = Context(admin, 120);
  auto idle = stub->Embed(idle_ctx.get());
  ASSERT_TRUE(idle->Write(header));
  pb::EmbedResponse ignored;
  while (idle->Read(&ignored)) {
  }
  const grpc::Status idle_status = idle->Finish();
  EXPECT_EQ(idle_status.error_code(), grpc::StatusCode::CANCELLED) << idle_status.error_message();
  EXPECT_LT(std::chrono::steady_clock::now() - started, std::chrono::seconds(60));
  EXPECT_TRUE(WaitForLog(server, "rpc=Embed cancelled by the server: upload idle")) << server.Log();

  // Busy but endless: a chunk every 200 ms is never idle (2 s), and max_call
  // (6 s) ends it.
  auto busy_ctx = Context(admin, 120);
  auto busy = stub->Embed(busy_ctx.get());
  ASSERT_TRUE(busy->Write(header));
  int sent = 0;
  while (busy->Write(chunk) && sent < 600) {  // 120 s at most
    ++sent;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  while (busy->Read(&ignored)) {
  }
  const grpc::Status busy_status = busy->Finish();
  EXPECT_EQ(busy_status.error_code(), grpc::StatusCode::CANCELLED) << busy_status.error_message();
  EXPECT_GE(sent, 5);
  EXPECT_LT(sent, 600);
  EXPECT_TRUE(WaitForLog(server, "cancelled by the server: call longer than max_call_seconds"))
      << server.Log();
  EXPECT_EQ(server.Stop(), 0);
}

// Issue 14, finding 4, through the real client: `audit verify --json` returns
// the head; restoring an older copy of the escrow passes a plain verify but
// fails against that head as --anchor; emptying the log fails any verify.
TEST(ServerLifecycleTest, RegressionRollbackFailsTheAnchorAndAnEmptiedLogFails) {
  const std::string client = POINTMARK_CLIENT_BIN;
  if (!std::filesystem::exists(client)) GTEST_SKIP() << "no client binary at " << client;
  TempDir dir;
  const std::string data = dir.path() + "/data";
  ServerProcess server(data);
  const std::string admin = server.Init();
  auto run = [&](const std::string& args, std::string* out) {
    return testing::RunCommand(
        client + " --server " + server.address() + " --token " + admin + " " + args + " 2>&1", out);
  };
  std::string out;
  ASSERT_TRUE(server.Start()) << server.Log();
  ASSERT_EQ(server.Stop(), 0);
  std::filesystem::copy_file(data + "/escrow.db", dir.path() + "/old.db");

  ASSERT_TRUE(server.Start({"--audit-head-log-seconds", "1"})) << server.Log();
  // Genesis, CreateKey, CreateEvidenceKey and CreateToken of init.
  EXPECT_NE(server.Log().find("audit head 4:"), std::string::npos) << server.Log();
  ASSERT_EQ(run("tokens create --name later --role legal", &out), 0) << out;
  ASSERT_EQ(run("audit verify --json", &out), 0) << out;
  const nlohmann::json verified = nlohmann::json::parse(out, nullptr, false);
  ASSERT_TRUE(verified.is_object()) << out;
  EXPECT_EQ(verified.value("ok", false), true) << out;
  ASSERT_TRUE(verified["head"].is_object()) << out;
  const uint64_t seq = verified["head"].value("seq", uint64_t{0});
  const std::string hash = verified["head"].value("hash", "");
  EXPECT_EQ(verified.value("entries", uint64_t{0}), seq) << out;
  ASSERT_EQ(hash.size(), 64u) << out;
  const std::string anchor = std::to_string(seq) + ":" + hash;
  ASSERT_EQ(run("audit verify --anchor " + anchor, &out), 0) << out;
  EXPECT_NE(out.find("holds the anchor"), std::string::npos) << out;
  EXPECT_NE(server.Log().find("intact: head " + anchor), std::string::npos) << server.Log();
  // The periodic line, within a second or two; each verify is itself audited,
  // so the head has moved on by then.
  const std::string periodic = "audit head " + std::to_string(seq + 2) + ":";
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (server.Log().find(periodic) == std::string::npos &&
         std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_NE(server.Log().find(periodic), std::string::npos) << server.Log();
  EXPECT_EQ(run("audit verify --anchor 3:xyz", &out), 3) << out;  // INVALID_ARGUMENT
  ASSERT_EQ(server.Stop(), 0);

  // Roll the escrow back to the copy taken before the token was created.
  std::filesystem::copy_file(dir.path() + "/old.db", data + "/escrow.db",
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::remove(data + "/escrow.db-wal");
  std::filesystem::remove(data + "/escrow.db-shm");
  ASSERT_TRUE(server.Start()) << server.Log();
  EXPECT_EQ(run("audit verify", &out), 0) << out;  // the older copy is self-consistent
  EXPECT_EQ(run("audit verify --anchor " + anchor, &out), 1) << out;
  EXPECT_NE(out.find("rolled back"), std::string::npos) << out;
  ASSERT_EQ(server.Stop(), 0);

  {
    auto db = storage::Database::Open(data + "/escrow.db");
    ASSERT_TRUE(db.ok()) << db.status().ToString();
    ASSERT_TRUE(db->Exec("DELETE FROM audit_log; DELETE FROM meta WHERE key = 'audit_head'").ok());
  }
  ASSERT_TRUE(server.Start()) << server.Log();
  EXPECT_EQ(run("audit verify --json", &out), 1) << out;
  const nlohmann::json emptied = nlohmann::json::parse(out, nullptr, false);
  ASSERT_TRUE(emptied.is_object()) << out;
  EXPECT_EQ(emptied.value("ok", true), false);
  EXPECT_NE(emptied.value("problem", "").find("head record is missing"), std::string::npos) << out;
}

// TLS with a required client certificate (mTLS): a client with the
// certificate gets through, one without it or without TLS does not.
TEST(ServerTlsTest, MutualTlsAdmitsOnlyClientsWithACertificate) {
  TempDir dir;
  const std::string d = dir.path();
  std::string out;
  if (testing::RunCommand("openssl version", &out) != 0) GTEST_SKIP() << "no openssl binary";
  ASSERT_EQ(testing::RunCommand("openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj "
                                "/CN=localhost -addext subjectAltName=DNS:localhost,IP:127.0.0.1"
                                " -keyout " +
                                    d + "/key.pem -out " + d + "/cert.pem 2>&1",
                                &out),
            0)
      << out;
  const std::string cert = testing::ReadWholeFile(d + "/cert.pem");
  const std::string key = testing::ReadWholeFile(d + "/key.pem");
  grpc::SslCredentialsOptions with_cert{cert, key, cert};
  ServerProcess server(d + "/data");
  const std::string admin = server.Init();
  ASSERT_TRUE(server.Start({"--tls-cert", d + "/cert.pem", "--tls-key", d + "/key.pem",
                            "--tls-client-ca", d + "/cert.pem"},
                           grpc::SslCredentials(with_cert)))
      << server.Log();
  EXPECT_NE(server.Log().find("(mTLS)"), std::string::npos);
  auto keys = pb::KeyService::NewStub(server.channel());
  pb::ListKeysResponse listed;
  EXPECT_TRUE(keys->ListKeys(Context(admin).get(), pb::ListKeysRequest(), &listed).ok());

  for (auto creds : {grpc::SslCredentials(grpc::SslCredentialsOptions{cert, "", ""}),
                     grpc::InsecureChannelCredentials()}) {
    auto stub = pb::KeyService::NewStub(grpc::CreateChannel(server.address(), creds));
    auto ctx = Context(admin, 5);
    grpc::Status s = stub->ListKeys(ctx.get(), pb::ListKeysRequest(), &listed);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE) << s.error_message();
  }
  EXPECT_EQ(server.Stop(), 0);
}

}  // namespace
}  // namespace pointmark::server
