// The gRPC handlers: thin adapters from the wire to the service classes.
//
// A handler authenticates and authorizes the caller (Authenticator + the role
// table), converts the request (proto_convert.h), streams uploads in
// (UploadBuffer) and results out, forwards cancellation and the deadline,
// converts the status (status_convert.h) and logs one line per RPC:
//   rpc=Embed caller=tok_0123456789abcdef status=OK duration_ms=812 in_bytes=418235
//   out_bytes=418301
// Logic lives in the service classes; nothing here touches storage directly
// except the best-effort audit entry of a failed authenticated call.
#pragma once

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <functional>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "server/admin_services.h"
#include "server/authenticator.h"
#include "server/call_drain.h"
#include "server/call_watchdog.h"
#include "server/embed_service.h"
#include "server/identify_service.h"
#include "server/memory_budget.h"
#include "server/refusal_audit.h"
#include "server/roles.h"
#include "server/trace_service.h"
#include "server/verify_service.h"
#include "server/work_limiter.h"

namespace pointmark::server {

// Everything the handlers use; not owned, must outlive the handlers.
struct HandlerDeps {
  storage::Escrow* escrow = nullptr;
  Authenticator* authenticator = nullptr;
  EmbedService* embed = nullptr;
  VerifyService* verify = nullptr;
  IdentifyService* identify = nullptr;
  TraceService* trace = nullptr;
  AssetAdmin* assets = nullptr;
  KeyAdmin* keys = nullptr;
  TokenAdmin* tokens = nullptr;
  ClaimAdmin* claims = nullptr;
  MaintenanceAdmin* maintenance = nullptr;
  // Audits refused and failed calls of known callers. Required.
  RefusalAuditor* refusals = nullptr;
  // Open Embed/Verify/Identify streams (TryAcquire: a full gate is RESOURCE_EXHAUSTED).
  WorkLimiter* stream_gate = nullptr;
  // Bytes all upload buffers may hold together; a stream reserves a declared
  // size at its header and the rest as chunks arrive. Required.
  MemoryBudget* upload_budget = nullptr;
  // Cancels idle uploads and over-long Embed/Verify/Identify calls. Optional.
  CallWatchdog* watchdog = nullptr;
  // Every RPC registers here; once draining, new ones are UNAVAILABLE. Required.
  CallDrain* drain = nullptr;
  uint64_t max_upload_bytes = 256ull << 20;
  // Size of the marked-cloud chunks Embed sends. Default 1 MiB.
  size_t chunk_bytes = 1 << 20;
};

// Byte counts for the RPC's log line.
struct CallStats {
  uint64_t in_bytes = 0;
  uint64_t out_bytes = 0;
};

// The common frame of every handler: authenticate, authorize, run `body`,
// audit a failure of an authenticated caller (best effort), log, convert.
grpc::Status RunRpc(const HandlerDeps& deps, grpc::ServerContext* context, Rpc rpc,
                    CallStats* stats, const std::function<Status(const CallContext&)>& body);

class WatermarkHandler final : public ::pointmark::v1::WatermarkService::Service {
 public:
  explicit WatermarkHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status Embed(grpc::ServerContext* context,
                     grpc::ServerReaderWriter<::pointmark::v1::EmbedResponse,
                                              ::pointmark::v1::EmbedRequest>* stream) override;
  grpc::Status Verify(grpc::ServerContext* context,
                      grpc::ServerReaderWriter<::pointmark::v1::VerifyResponse,
                                               ::pointmark::v1::VerifyRequest>* stream) override;
  grpc::Status Identify(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<::pointmark::v1::IdentifyResponse, ::pointmark::v1::IdentifyRequest>*
          stream) override;
  grpc::Status Trace(grpc::ServerContext* context,
                     grpc::ServerReaderWriter<::pointmark::v1::TraceResponse,
                                              ::pointmark::v1::TraceRequest>* stream) override;

 private:
  HandlerDeps deps_;
};

class AssetHandler final : public ::pointmark::v1::AssetService::Service {
 public:
  explicit AssetHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status GetAsset(grpc::ServerContext* context, const ::pointmark::v1::GetAssetRequest* req,
                        ::pointmark::v1::Asset* resp) override;
  grpc::Status ListAssets(grpc::ServerContext* context,
                          const ::pointmark::v1::ListAssetsRequest* req,
                          ::pointmark::v1::ListAssetsResponse* resp) override;

 private:
  HandlerDeps deps_;
};

class KeyHandler final : public ::pointmark::v1::KeyService::Service {
 public:
  explicit KeyHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status CreateKey(grpc::ServerContext* context, const ::pointmark::v1::CreateKeyRequest* req,
                         ::pointmark::v1::KeyVersion* resp) override;
  grpc::Status RotateKey(grpc::ServerContext* context, const ::pointmark::v1::RotateKeyRequest* req,
                         ::pointmark::v1::KeyVersion* resp) override;
  grpc::Status ListKeys(grpc::ServerContext* context, const ::pointmark::v1::ListKeysRequest* req,
                        ::pointmark::v1::ListKeysResponse* resp) override;
  grpc::Status SetKeyVersionEnabled(grpc::ServerContext* context,
                                    const ::pointmark::v1::SetKeyVersionEnabledRequest* req,
                                    ::pointmark::v1::KeyVersion* resp) override;
  grpc::Status RotateEvidenceKey(grpc::ServerContext* context,
                                 const ::pointmark::v1::RotateEvidenceKeyRequest* req,
                                 ::pointmark::v1::EvidenceKey* resp) override;

 private:
  HandlerDeps deps_;
};

class ClaimHandler final : public ::pointmark::v1::ClaimService::Service {
 public:
  explicit ClaimHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status GetClaim(grpc::ServerContext* context, const ::pointmark::v1::GetClaimRequest* req,
                        ::pointmark::v1::Claim* resp) override;
  grpc::Status ListClaims(grpc::ServerContext* context,
                          const ::pointmark::v1::ListClaimsRequest* req,
                          ::pointmark::v1::ListClaimsResponse* resp) override;
  grpc::Status VerifyAuditLog(grpc::ServerContext* context,
                              const ::pointmark::v1::VerifyAuditLogRequest* req,
                              ::pointmark::v1::VerifyAuditLogResponse* resp) override;
  grpc::Status GetClaimReport(grpc::ServerContext* context,
                              const ::pointmark::v1::GetClaimReportRequest* req,
                              ::pointmark::v1::ClaimReport* resp) override;
  grpc::Status ListEvidenceKeys(grpc::ServerContext* context,
                                const ::pointmark::v1::ListEvidenceKeysRequest* req,
                                ::pointmark::v1::ListEvidenceKeysResponse* resp) override;

 private:
  HandlerDeps deps_;
};

class TokenHandler final : public ::pointmark::v1::TokenService::Service {
 public:
  explicit TokenHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status CreateToken(grpc::ServerContext* context,
                           const ::pointmark::v1::CreateTokenRequest* req,
                           ::pointmark::v1::CreateTokenResponse* resp) override;
  grpc::Status ListTokens(grpc::ServerContext* context,
                          const ::pointmark::v1::ListTokensRequest* req,
                          ::pointmark::v1::ListTokensResponse* resp) override;
  grpc::Status RevokeToken(grpc::ServerContext* context,
                           const ::pointmark::v1::RevokeTokenRequest* req,
                           ::pointmark::v1::Token* resp) override;

 private:
  HandlerDeps deps_;
};

class MaintenanceHandler final : public ::pointmark::v1::MaintenanceService::Service {
 public:
  explicit MaintenanceHandler(HandlerDeps deps) : deps_(deps) {}
  grpc::Status CollectGarbage(grpc::ServerContext* context,
                              const ::pointmark::v1::CollectGarbageRequest* req,
                              ::pointmark::v1::CollectGarbageResponse* resp) override;

 private:
  HandlerDeps deps_;
};

}  // namespace pointmark::server
