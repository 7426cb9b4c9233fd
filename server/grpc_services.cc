#include "server/grpc_services.h"

#include <spdlog/spdlog.h>

#include <algorithm>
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
      pb::Progress* p = response.mutable_progress();
      p->set_stage(std::string(stage));
      p->set_fraction(std::clamp(fraction, 0.0, 1.0));
      p->set_message(std::string(message));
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

// Reads header + chunks of an upload stream into `upload`; `on_header`
// converts the header (and may refuse it) when it arrives.
template <typename Request, typename Header>
Status ReadUpload(grpc::ServerContext* context, grpc::internal::ReaderInterface<Request>* reader,
                  UploadBuffer* upload, const ProgressSink& progress, uint64_t* declared,
                  const std::function<Status(const Header&)>& on_header) {
  Request request;
  while (reader->Read(&request)) {
    if (request.has_header()) {
      PM_RETURN_IF_ERROR(upload->OnHeader(request.header().size_bytes()));
      *declared = request.header().size_bytes();
      PM_RETURN_IF_ERROR(on_header(request.header()));
    } else if (request.has_chunk()) {
      PM_RETURN_IF_ERROR(upload->OnChunk(request.chunk().data()));
      if (*declared > 0) {
        progress("upload", static_cast<double>(upload->size()) / *declared, {});
      }
    } else {
      return InvalidArgument("a request message has neither header nor chunk");
    }
  }
  if (context->IsCancelled()) return Cancelled("the client cancelled the upload");
  PM_RETURN_IF_ERROR(upload->Finish());
  progress("upload", 1, {});
  return Status::Ok();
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
  Result<storage::Principal> principal =
      in_flight.ok() ? deps.authenticator->Authenticate(AuthorizationOf(*context))
                     : Result<storage::Principal>(in_flight.status());
  if (!principal.ok()) {
    status = principal.status();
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
      // Refused or failed attempts by a known caller are evidence too. The
      // call has failed already, so a failure to record it is only logged.
      Status audited = deps.escrow->AppendAudit(
          {caller, std::string(info.name), "", std::string(StatusCodeName(status.code()))});
      if (!audited.ok())
        spdlog::error("audit append failed: {}", BoundMessage(audited.ToString(), 300));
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
  CallStats stats;
  return RunRpc(deps_, context, Rpc::kEmbed, &stats, [&](const CallContext& base) -> Status {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot open_stream, deps_.stream_gate->TryAcquire());
    StreamWriter<pb::EmbedResponse, pb::EmbedRequest> writer(stream, &stats);
    ProgressSink progress = writer.Sink();
    UploadBuffer upload(deps_.max_upload_bytes);
    std::optional<EmbedRequestData> header;
    uint64_t declared = 0;
    Status read = ReadUpload<pb::EmbedRequest, pb::EmbedHeader>(
        context, stream, &upload, progress, &declared, [&](const pb::EmbedHeader& h) -> Status {
          PM_ASSIGN_OR_RETURN(header, EmbedHeaderFromProto(h));
          return Status::Ok();
        });
    stats.in_bytes = upload.size();
    PM_RETURN_IF_ERROR(read);
    CallContext call = base;
    call.progress = progress;
    PM_ASSIGN_OR_RETURN(EmbedOutcome outcome,
                        deps_.embed->Embed(call, *header, upload.TakeBytes()));

    pb::EmbedResponse result;
    EmbedResultToProto(outcome, result.mutable_result());
    if (!writer.Write(result)) return Cancelled("the client went away before the result");
    const std::string& bytes = outcome.marked_bytes;
    for (size_t offset = 0; offset < bytes.size(); offset += deps_.chunk_bytes) {
      if (context->IsCancelled()) return Cancelled("the client cancelled the download");
      pb::EmbedResponse chunk;
      chunk.mutable_chunk()->set_data(bytes.substr(offset, deps_.chunk_bytes));
      if (!writer.Write(chunk)) return Cancelled("the client went away during the download");
    }
    return Status::Ok();
  });
}

grpc::Status WatermarkHandler::Verify(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<pb::VerifyResponse, pb::VerifyRequest>* stream) {
  CallStats stats;
  return RunRpc(deps_, context, Rpc::kVerify, &stats, [&](const CallContext& base) -> Status {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot open_stream, deps_.stream_gate->TryAcquire());
    StreamWriter<pb::VerifyResponse, pb::VerifyRequest> writer(stream, &stats);
    ProgressSink progress = writer.Sink();
    UploadBuffer upload(deps_.max_upload_bytes);
    std::optional<VerifyRequestData> header;
    uint64_t declared = 0;
    Status read = ReadUpload<pb::VerifyRequest, pb::VerifyHeader>(
        context, stream, &upload, progress, &declared, [&](const pb::VerifyHeader& h) -> Status {
          PM_ASSIGN_OR_RETURN(header, VerifyHeaderFromProto(h));
          return Status::Ok();
        });
    stats.in_bytes = upload.size();
    PM_RETURN_IF_ERROR(read);
    CallContext call = base;
    call.progress = progress;
    PM_ASSIGN_OR_RETURN(VerifyOutcome outcome,
                        deps_.verify->Verify(call, *header, upload.TakeBytes()));
    pb::VerifyResponse response;
    VerifyReportToProto(outcome, response.mutable_report());
    if (!writer.Write(response)) return Cancelled("the client went away before the report");
    return Status::Ok();
  });
}

// ---- AssetService ----

grpc::Status AssetHandler::GetAsset(grpc::ServerContext* context, const pb::GetAssetRequest* req,
                                    pb::Asset* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kGetAsset, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(AssetView view, deps_.assets->Get(call, req->asset_id()));
    AssetToProto(view, resp);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status AssetHandler::ListAssets(grpc::ServerContext* context,
                                      const pb::ListAssetsRequest* req,
                                      pb::ListAssetsResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kListAssets, &stats, [&](const CallContext& call) -> Status {
    if (req->page_size() > 1'000'000) return InvalidArgument("page_size is out of range");
    PM_ASSIGN_OR_RETURN(
        auto page, deps_.assets->List(call, static_cast<int>(req->page_size()), req->page_token()));
    for (const AssetView& view : page.items) AssetToProto(view, resp->add_assets());
    resp->set_next_page_token(page.next_page_token);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

// ---- KeyService ----

grpc::Status KeyHandler::CreateKey(grpc::ServerContext* context, const pb::CreateKeyRequest* req,
                                   pb::KeyVersion* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kCreateKey, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto info, deps_.keys->Create(call, req->name()));
    KeyVersionToProto(info, resp);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status KeyHandler::RotateKey(grpc::ServerContext* context, const pb::RotateKeyRequest* req,
                                   pb::KeyVersion* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kRotateKey, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto info, deps_.keys->Rotate(call, req->name()));
    KeyVersionToProto(info, resp);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status KeyHandler::ListKeys(grpc::ServerContext* context, const pb::ListKeysRequest* req,
                                  pb::ListKeysResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kListKeys, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto versions, deps_.keys->List(call, req->name()));
    for (const auto& v : versions) KeyVersionToProto(v, resp->add_versions());
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status KeyHandler::SetKeyVersionEnabled(grpc::ServerContext* context,
                                              const pb::SetKeyVersionEnabledRequest* req,
                                              pb::KeyVersion* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(
      deps_, context, Rpc::kSetKeyVersionEnabled, &stats, [&](const CallContext& call) -> Status {
        PM_ASSIGN_OR_RETURN(
            auto info, deps_.keys->SetEnabled(call, req->name(), req->version(), req->enabled()));
        KeyVersionToProto(info, resp);
        stats.out_bytes = resp->ByteSizeLong();
        return Status::Ok();
      });
}

// ---- ClaimService ----

grpc::Status ClaimHandler::GetClaim(grpc::ServerContext* context, const pb::GetClaimRequest* req,
                                    pb::Claim* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kGetClaim, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto claim, deps_.claims->Get(call, req->claim_id()));
    ClaimToProto(claim, resp);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status ClaimHandler::ListClaims(grpc::ServerContext* context,
                                      const pb::ListClaimsRequest* req,
                                      pb::ListClaimsResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kListClaims, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(ClaimQuery query, ClaimQueryFromProto(*req));
    PM_ASSIGN_OR_RETURN(auto page, deps_.claims->List(call, query));
    for (const auto& claim : page.items) ClaimToProto(claim, resp->add_claims());
    resp->set_next_page_token(page.next_page_token);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status ClaimHandler::VerifyAuditLog(grpc::ServerContext* context,
                                          const pb::VerifyAuditLogRequest* req,
                                          pb::VerifyAuditLogResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kVerifyAuditLog, &stats,
                [&](const CallContext& call) -> Status {
                  PM_ASSIGN_OR_RETURN(auto v, deps_.claims->VerifyAuditLog(call));
                  resp->set_ok(v.ok);
                  resp->set_entries(static_cast<uint64_t>(v.entries_checked));
                  resp->set_first_bad_seq(static_cast<uint64_t>(v.first_bad_seq));
                  resp->set_problem(v.reason);
                  stats.out_bytes = resp->ByteSizeLong();
                  return Status::Ok();
                });
}

// ---- TokenService ----

grpc::Status TokenHandler::CreateToken(grpc::ServerContext* context,
                                       const pb::CreateTokenRequest* req,
                                       pb::CreateTokenResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kCreateToken, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto token, deps_.tokens->Create(call, req->name(), req->role()));
    TokenToProto(token.info, resp->mutable_token());
    resp->set_secret(token.token);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status TokenHandler::ListTokens(grpc::ServerContext* context,
                                      const pb::ListTokensRequest* req,
                                      pb::ListTokensResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kListTokens, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto tokens, deps_.tokens->List(call));
    for (const auto& t : tokens) TokenToProto(t, resp->add_tokens());
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

grpc::Status TokenHandler::RevokeToken(grpc::ServerContext* context,
                                       const pb::RevokeTokenRequest* req, pb::Token* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kRevokeToken, &stats, [&](const CallContext& call) -> Status {
    PM_ASSIGN_OR_RETURN(auto info, deps_.tokens->Revoke(call, req->token_id()));
    TokenToProto(info, resp);
    stats.out_bytes = resp->ByteSizeLong();
    return Status::Ok();
  });
}

// ---- MaintenanceService ----

grpc::Status MaintenanceHandler::CollectGarbage(grpc::ServerContext* context,
                                                const pb::CollectGarbageRequest* req,
                                                pb::CollectGarbageResponse* resp) {
  CallStats stats{req->ByteSizeLong(), 0};
  return RunRpc(deps_, context, Rpc::kCollectGarbage, &stats,
                [&](const CallContext& call) -> Status {
                  PM_ASSIGN_OR_RETURN(GcOutcome gc, deps_.maintenance->CollectGarbage(call));
                  resp->set_removed_blobs(gc.report.removed.size());
                  resp->set_removed_bytes(gc.report.removed_bytes);
                  resp->set_removed_temp_files(gc.report.removed_temp_files);
                  resp->set_kept_referenced(gc.report.kept_referenced);
                  resp->set_kept_young(gc.report.kept_young);
                  resp->set_grace_seconds(static_cast<uint64_t>(gc.grace_us / 1000000));
                  stats.out_bytes = resp->ByteSizeLong();
                  return Status::Ok();
                });
}

}  // namespace pointmark::server
