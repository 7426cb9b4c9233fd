#include "server/grpc_services.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <mutex>
#include <optional>

#include "server/progress_throttle.h"
#include "server/proto_convert.h"
#include "server/status_convert.h"
#include "server/upload.h"

namespace pointmark::server {
namespace {

std::optional<std::string_view> AuthorizationOf(const grpc::ServerContext& context) {
  const auto& metadata = context.client_metadata();
  auto it = metadata.find("authorization");
  if (it == metadata.end()) return std::nullopt;
  return std::string_view(it->second.data(), it->second.size());
}

// Serialises writes to one server stream (core reports progress from several
// threads) and turns progress events into throttled Progress messages.
template <typename Response, typename Request>
class StreamWriter {
 public:
  StreamWriter(grpc::ServerReaderWriter<Response, Request>* stream, CallStats* stats)
      : stream_(stream), stats_(stats) {}

  bool Write(const Response& response) {
    std::lock_guard lock(mu_);
    stats_->out_bytes += response.ByteSizeLong();
    return stream_->Write(response);
  }

  ProgressSink Sink() {
    return [this](std::string_view stage, double fraction, std::string_view message) {
      if (!throttle_.ShouldSend(stage, fraction, !message.empty())) return;
      Response response;
      ProgressToProto(stage, fraction, message, response.mutable_progress());
      // A failed write means the client left; cancellation stops the work.
      Write(response);
    };
  }

 private:
  grpc::ServerReaderWriter<Response, Request>* stream_;
  CallStats* stats_;
  ProgressThrottle throttle_;
  std::mutex mu_;
};

// Reads header + chunks of an upload stream into `upload`, reserving its
// bytes in `budget` (the declared size at the header, then as data arrives);
// `on_header` converts the header (and may refuse it) when it arrives. The
// caller sends the final "upload" 1 event once it has accepted the upload.
template <typename Request, typename Header>
Status ReadUpload(grpc::ServerContext* context, grpc::internal::ReaderInterface<Request>* reader,
                  UploadBuffer* upload, MemoryBudget::Reservation* budget,
                  CallWatchdog::Watch* watch, const ProgressSink& progress, uint64_t* declared,
                  const std::function<Status(const Header&)>& on_header) {
  Request request;
  while (reader->Read(&request)) {
    watch->Touch();
    if (request.has_header()) {
      PM_RETURN_IF_ERROR(upload->OnHeader(request.header().size_bytes()));
      *declared = request.header().size_bytes();
      PM_RETURN_IF_ERROR(budget->GrowTo(*declared));
      PM_RETURN_IF_ERROR(on_header(request.header()));
    } else if (request.has_chunk()) {
      PM_RETURN_IF_ERROR(budget->GrowTo(upload->size() + request.chunk().data().size()));
      PM_RETURN_IF_ERROR(upload->OnChunk(request.chunk().data()));
      if (*declared > 0) {
        progress("upload", static_cast<double>(upload->size()) / *declared, {});
      }
    } else {
      return InvalidArgument("a request message has neither header nor chunk");
    }
  }
  watch->UploadDone();
  if (context->IsCancelled()) return Cancelled("the upload was cancelled");
  return upload->Finish();
}

// A unary RPC in RunRpc's frame: `service(call)` returns a Result<T> and
// `to_proto(value, response)` fills the response from its value. The log line
// counts the request's and (on success) the response's serialized bytes.
template <typename Request, typename Response, typename Service, typename ToProto>
grpc::Status RunUnary(const HandlerDeps& deps, grpc::ServerContext* context, Rpc rpc,
                      const Request& request, Response* response, Service&& service,
                      ToProto&& to_proto) {
  CallStats stats{request.ByteSizeLong(), 0};
  return RunRpc(deps, context, rpc, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto value, service(call));
    to_proto(value, response);
    stats.out_bytes = response->ByteSizeLong();
    return Status::Ok();
  });
}

// An upload stream (Embed, Verify, Identify) in RunRpc's frame. Holds a stream-gate slot
// for the whole call (a full gate is kResourceExhausted), reads the header
// (converted by `from_proto`, which may refuse it) and the chunks, then runs
// `body(call, header, bytes, writer)`: `call` streams progress through
// `writer`, the StreamWriter for everything the body sends.
template <typename Response, typename Request, typename HeaderProto, typename HeaderData,
          typename Body>
grpc::Status RunUpload(const HandlerDeps& deps, grpc::ServerContext* context, Rpc rpc,
                       grpc::ServerReaderWriter<Response, Request>* stream,
                       Result<HeaderData> (*from_proto)(const HeaderProto&), Body&& body) {
  CallStats stats;
  return RunRpc(deps, context, rpc, &stats, [&](const CallContext& base) -> Status {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot open_stream, deps.stream_gate->TryAcquire());
    StreamWriter<Response, Request> writer(stream, &stats);
    ProgressSink progress = writer.Sink();
    UploadBuffer upload(deps.max_upload_bytes);
    // Held until the body returns: the bytes live on in the body's parse.
    MemoryBudget::Reservation reserved(deps.upload_budget);
    CallWatchdog::Watch watch =
        deps.watchdog != nullptr
            ? deps.watchdog->Register(context, std::string(GetRpcInfo(rpc).name))
            : CallWatchdog::Watch();
    std::optional<HeaderData> header;
    uint64_t declared = 0;
    Status read =
        ReadUpload<Request, HeaderProto>(context, stream, &upload, &reserved, &watch, progress,
                                         &declared, [&](const HeaderProto& h) -> Status {
                                           PM_ASSIGN_OR_RETURN(header, from_proto(h));
                                           return Status::Ok();
                                         });
    stats.in_bytes = upload.size();
    PM_RETURN_IF_ERROR(read);
    // An upload can take long; a token revoked meanwhile gets no work started
    // (and the commit checks again, RequireNotRevoked, for work already running).
    Result<storage::Principal> still = deps.authenticator->Authenticate(AuthorizationOf(*context));
    if (!still.ok()) {
      if (still.status().code() != StatusCode::kUnauthenticated) return still.status();
      return Unauthenticated("the token was revoked during the upload; no work was started");
    }
    progress("upload", 1, {});  // accepted: from here the call waits for a worker
    CallContext call = base;
    call.progress = progress;
    return body(call, *header, upload.TakeBytes(), writer);
  });
}

}  // namespace

grpc::Status RunRpc(const HandlerDeps& deps, grpc::ServerContext* context, Rpc rpc,
                    CallStats* stats, const std::function<Status(const CallContext&)>& body) {
  const auto start = std::chrono::steady_clock::now();
  const RpcInfo& info = GetRpcInfo(rpc);
  std::string caller = "-";
  Status status;
  // Held until the handler returns, so a shutdown drains this call first.
  Result<CallDrain::Call> in_flight = deps.drain->Enter();
  std::string revoked_id;
  Result<storage::Principal> principal =
      in_flight.ok() ? deps.authenticator->Authenticate(AuthorizationOf(*context), &revoked_id)
                     : Result<storage::Principal>(in_flight.status());
  if (!principal.ok()) {
    status = principal.status();
    // A revoked token still in use is evidence (a leaked or forgotten secret):
    // audited under its id, windowed like other refusals. Unknown tokens are not.
    if (!revoked_id.empty()) {
      caller = revoked_id;  // the log names it too, as the audit does
      deps.refusals->Record(revoked_id, info.name, StatusCodeName(status.code()));
    }
  } else {
    caller = principal->token_id;
    status = CheckRole(principal->role, rpc);
    if (status.ok()) {
      CallContext call;
      call.caller = *principal;
      call.cancelled = [context] { return context->IsCancelled(); };
      call.deadline = context->deadline();
      // Nothing may escape as gRPC's UNKNOWN: an exception (a bug, or
      // std::bad_alloc) becomes INTERNAL or RESOURCE_EXHAUSTED here.
      try {
        status = body(call);
      } catch (const std::bad_alloc&) {
        status = ResourceExhausted("out of memory while handling the call");
      } catch (const std::exception& e) {
        status = Internal(std::string("unexpected exception: ") + e.what());
      }
      if (!status.ok() && context->IsCancelled() && status.code() != StatusCode::kCancelled) {
        // Work stopped because the client went away; say so, not what failed after.
        status = Cancelled("the call was cancelled or its deadline passed: " + status.message());
      }
    }
    if (!status.ok()) {
      // Refused or failed attempts by a known caller are evidence too; repeats
      // within a window are counted into one entry (refusal_audit.h).
      deps.refusals->Record(caller, info.name, StatusCodeName(status.code()));
    }
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const auto level =
      status.code() == StatusCode::kInternal || status.code() == StatusCode::kDataLoss
          ? spdlog::level::err
          : spdlog::level::info;
  if (status.ok()) {
    spdlog::log(level, "rpc={} caller={} status=OK duration_ms={:.1f} in_bytes={} out_bytes={}",
                info.name, caller, ms, stats->in_bytes, stats->out_bytes);
  } else {
    spdlog::log(level,
                "rpc={} caller={} status={} duration_ms={:.1f} in_bytes={} out_bytes={} "
                "error=\"{}\"",
                info.name, caller, StatusCodeName(status.code()), ms, stats->in_bytes,
                stats->out_bytes, BoundMessage(status.message(), 300));
  }
  return ToGrpcStatus(status);
}

// ---- WatermarkService ----

grpc::Status WatermarkHandler::Embed(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<pb::EmbedResponse, pb::EmbedRequest>* stream) {
  auto embed = [&](const CallContext& call, const EmbedRequestData& header, std::string bytes,
                   auto& writer) -> Status {
    PM_ASSIGN_OR_RETURN(EmbedOutcome outcome, deps_.embed->Embed(call, header, std::move(bytes)));
    pb::EmbedResponse result;
    EmbedResultToProto(outcome, result.mutable_result());
    if (!writer.Write(result)) return Cancelled("the client went away before the result");
    const std::string& marked = outcome.marked_bytes;
    for (size_t offset = 0; offset < marked.size(); offset += deps_.chunk_bytes) {
      if (context->IsCancelled()) return Cancelled("the client cancelled the download");
      pb::EmbedResponse chunk;
      chunk.mutable_chunk()->set_data(marked.substr(offset, deps_.chunk_bytes));
      if (!writer.Write(chunk)) return Cancelled("the client went away during the download");
    }
    return Status::Ok();
  };
  return RunUpload(deps_, context, Rpc::kEmbed, stream, EmbedHeaderFromProto, embed);
}

grpc::Status WatermarkHandler::Verify(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<pb::VerifyResponse, pb::VerifyRequest>* stream) {
  auto verify = [&](const CallContext& call, const VerifyRequestData& header, std::string bytes,
                    auto& writer) -> Status {
    PM_ASSIGN_OR_RETURN(VerifyOutcome outcome,
                        deps_.verify->Verify(call, header, std::move(bytes)));
    pb::VerifyResponse response;
    VerifyReportToProto(outcome, response.mutable_report());
    if (!writer.Write(response)) return Cancelled("the client went away before the report");
    return Status::Ok();
  };
  return RunUpload(deps_, context, Rpc::kVerify, stream, VerifyHeaderFromProto, verify);
}

grpc::Status WatermarkHandler::Identify(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<pb::IdentifyResponse, pb::IdentifyRequest>* stream) {
  auto identify = [&](const CallContext& call, const IdentifyRequestData& header, std::string bytes,
                      auto& writer) -> Status {
    PM_ASSIGN_OR_RETURN(IdentifyOutcome outcome,
                        deps_.identify->Identify(call, header, std::move(bytes)));
    pb::IdentifyResponse response;
    IdentifyReportToProto(outcome, response.mutable_report());
    if (!writer.Write(response)) return Cancelled("the client went away before the report");
    return Status::Ok();
  };
  return RunUpload(deps_, context, Rpc::kIdentify, stream, IdentifyHeaderFromProto, identify);
}

grpc::Status WatermarkHandler::Trace(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<pb::TraceResponse, pb::TraceRequest>* stream) {
  auto trace = [&](const CallContext& call, const VerifyRequestData& header, std::string bytes,
                   auto& writer) -> Status {
    PM_ASSIGN_OR_RETURN(TraceOutcome outcome, deps_.trace->Trace(call, header, std::move(bytes)));
    pb::TraceResponse response;
    TraceReportToProto(outcome, response.mutable_report());
    if (!writer.Write(response)) return Cancelled("the client went away before the report");
    return Status::Ok();
  };
  return RunUpload(deps_, context, Rpc::kTrace, stream, VerifyHeaderFromProto, trace);
}

// ---- AssetService ----

grpc::Status AssetHandler::GetAsset(grpc::ServerContext* context, const pb::GetAssetRequest* req,
                                    pb::Asset* resp) {
  return RunUnary(
      deps_, context, Rpc::kGetAsset, *req, resp,
      [&](const CallContext& call) { return deps_.assets->Get(call, req->asset_id()); },
      AssetToProto);
}

grpc::Status AssetHandler::ListAssets(grpc::ServerContext* context,
                                      const pb::ListAssetsRequest* req,
                                      pb::ListAssetsResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kListAssets, *req, resp,
      [&](const CallContext& call) -> Result<storage::Page<AssetView>> {
        PM_ASSIGN_OR_RETURN(int page_size, PageSizeFromProto(req->page_size()));
        return deps_.assets->List(call, page_size, req->page_token());
      },
      AssetPageToProto);
}

// ---- KeyService ----

grpc::Status KeyHandler::CreateKey(grpc::ServerContext* context, const pb::CreateKeyRequest* req,
                                   pb::KeyVersion* resp) {
  return RunUnary(
      deps_, context, Rpc::kCreateKey, *req, resp,
      [&](const CallContext& call) { return deps_.keys->Create(call, req->name()); },
      KeyVersionToProto);
}

grpc::Status KeyHandler::RotateKey(grpc::ServerContext* context, const pb::RotateKeyRequest* req,
                                   pb::KeyVersion* resp) {
  return RunUnary(
      deps_, context, Rpc::kRotateKey, *req, resp,
      [&](const CallContext& call) { return deps_.keys->Rotate(call, req->name()); },
      KeyVersionToProto);
}

grpc::Status KeyHandler::ListKeys(grpc::ServerContext* context, const pb::ListKeysRequest* req,
                                  pb::ListKeysResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kListKeys, *req, resp,
      [&](const CallContext& call) { return deps_.keys->List(call, req->name()); },
      KeyVersionsToProto);
}

grpc::Status KeyHandler::SetKeyVersionEnabled(grpc::ServerContext* context,
                                              const pb::SetKeyVersionEnabledRequest* req,
                                              pb::KeyVersion* resp) {
  return RunUnary(
      deps_, context, Rpc::kSetKeyVersionEnabled, *req, resp,
      [&](const CallContext& call) {
        return deps_.keys->SetEnabled(call, req->name(), req->version(), req->enabled());
      },
      KeyVersionToProto);
}

grpc::Status KeyHandler::RotateEvidenceKey(grpc::ServerContext* context,
                                           const pb::RotateEvidenceKeyRequest* req,
                                           pb::EvidenceKey* resp) {
  return RunUnary(
      deps_, context, Rpc::kRotateEvidenceKey, *req, resp,
      [&](const CallContext& call) { return deps_.keys->RotateEvidenceKey(call); },
      EvidenceKeyToProto);
}

// ---- ClaimService ----

grpc::Status ClaimHandler::GetClaim(grpc::ServerContext* context, const pb::GetClaimRequest* req,
                                    pb::Claim* resp) {
  return RunUnary(
      deps_, context, Rpc::kGetClaim, *req, resp,
      [&](const CallContext& call) { return deps_.claims->Get(call, req->claim_id()); },
      ClaimToProto);
}

grpc::Status ClaimHandler::ListClaims(grpc::ServerContext* context,
                                      const pb::ListClaimsRequest* req,
                                      pb::ListClaimsResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kListClaims, *req, resp,
      [&](const CallContext& call) -> Result<storage::Page<storage::Claim>> {
        PM_ASSIGN_OR_RETURN(ClaimQuery query, ClaimQueryFromProto(*req));
        return deps_.claims->List(call, query);
      },
      ClaimPageToProto);
}

grpc::Status ClaimHandler::VerifyAuditLog(grpc::ServerContext* context,
                                          const pb::VerifyAuditLogRequest* req,
                                          pb::VerifyAuditLogResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kVerifyAuditLog, *req, resp,
      [&](const CallContext& call) { return deps_.claims->VerifyAuditLog(call, req->anchor()); },
      AuditVerificationToProto);
}

grpc::Status ClaimHandler::GetClaimReport(grpc::ServerContext* context,
                                          const pb::GetClaimReportRequest* req,
                                          pb::ClaimReport* resp) {
  return RunUnary(
      deps_, context, Rpc::kGetClaimReport, *req, resp,
      [&](const CallContext& call) { return deps_.claims->Report(call, req->claim_id()); },
      ClaimReportToProto);
}

grpc::Status ClaimHandler::ListEvidenceKeys(grpc::ServerContext* context,
                                            const pb::ListEvidenceKeysRequest* req,
                                            pb::ListEvidenceKeysResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kListEvidenceKeys, *req, resp,
      [&](const CallContext& call) { return deps_.claims->EvidenceKeys(call); },
      EvidenceKeysToProto);
}

// ---- TokenService ----

grpc::Status TokenHandler::CreateToken(grpc::ServerContext* context,
                                       const pb::CreateTokenRequest* req,
                                       pb::CreateTokenResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kCreateToken, *req, resp,
      [&](const CallContext& call) { return deps_.tokens->Create(call, req->name(), req->role()); },
      NewTokenToProto);
}

grpc::Status TokenHandler::ListTokens(grpc::ServerContext* context,
                                      const pb::ListTokensRequest* req,
                                      pb::ListTokensResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kListTokens, *req, resp,
      [&](const CallContext& call) { return deps_.tokens->List(call); }, TokensToProto);
}

grpc::Status TokenHandler::RevokeToken(grpc::ServerContext* context,
                                       const pb::RevokeTokenRequest* req, pb::Token* resp) {
  return RunUnary(
      deps_, context, Rpc::kRevokeToken, *req, resp,
      [&](const CallContext& call) { return deps_.tokens->Revoke(call, req->token_id()); },
      TokenToProto);
}

// ---- MaintenanceService ----

grpc::Status MaintenanceHandler::CollectGarbage(grpc::ServerContext* context,
                                                const pb::CollectGarbageRequest* req,
                                                pb::CollectGarbageResponse* resp) {
  return RunUnary(
      deps_, context, Rpc::kCollectGarbage, *req, resp,
      [&](const CallContext& call) { return deps_.maintenance->CollectGarbage(call); },
      GcOutcomeToProto);
}

}  // namespace pointmark::server
