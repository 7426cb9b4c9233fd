// The RPC calls the end-to-end tests make over real gRPC: chunked uploads
// and the streaming Embed, Verify, Identify and Trace calls, each collecting
// what the stream answered.
#pragma once

#include <grpcpp/grpcpp.h>

#include <functional>
#include <string>
#include <vector>

#include "pointmark/v1/watermark.grpc.pb.h"
#include "server_process.h"

namespace pointmark::server::testing {

namespace pb = ::pointmark::v1;

inline constexpr size_t kChunk = 256 << 10;

template <typename Request, typename Header>
inline std::vector<Request> UploadMessages(const Header& header, const std::string& bytes,
                                           bool with_header = true) {
  std::vector<Request> messages;
  if (with_header) *messages.emplace_back().mutable_header() = header;
  for (size_t off = 0; off < bytes.size(); off += kChunk) {
    messages.emplace_back().mutable_chunk()->set_data(bytes.substr(off, kChunk));
  }
  return messages;
}

struct EmbedCall {
  grpc::Status status;
  pb::EmbedResult result;
  bool has_result = false;
  std::string marked;
  int progress_events = 0;
};

inline EmbedCall Embed(pb::WatermarkService::Stub& stub, const std::string& token,
                       const std::vector<pb::EmbedRequest>& messages,
                       const std::function<void()>& on_first_progress = nullptr) {
  EmbedCall call;
  auto ctx = Context(token);
  auto stream = stub.Embed(ctx.get());
  for (const auto& m : messages) {
    if (!stream->Write(m)) break;
  }
  stream->WritesDone();
  pb::EmbedResponse response;
  while (stream->Read(&response)) {
    if (response.has_progress()) {
      if (call.progress_events++ == 0 && on_first_progress) on_first_progress();
    } else if (response.has_result()) {
      call.result = response.result();
      call.has_result = true;
    } else if (response.has_chunk()) {
      call.marked += response.chunk().data();
    }
  }
  call.status = stream->Finish();
  return call;
}

inline EmbedCall EmbedBytes(pb::WatermarkService::Stub& stub, const std::string& token,
                            const std::string& bytes, const std::string& external_id = "",
                            bool small_params = true) {
  pb::EmbedHeader header;
  header.set_name("cloud.ply");
  header.set_external_id(external_id);
  header.set_size_bytes(bytes.size());
  if (small_params) *header.mutable_params() = SmallWireParams();
  return Embed(stub, token, UploadMessages<pb::EmbedRequest>(header, bytes));
}

struct VerifyCall {
  grpc::Status status;
  pb::VerifyReport report;
};

// Writes `messages` to an upload stream (Verify, Identify, Trace), keeps the
// last report it answers, and returns the stream's status.
template <typename Request, typename Response, typename Report>
inline grpc::Status StreamForReport(grpc::ClientReaderWriter<Request, Response>* stream,
                                    const std::vector<Request>& messages, Report* report,
                                    bool* has_report = nullptr) {
  for (const auto& m : messages) {
    if (!stream->Write(m)) break;
  }
  stream->WritesDone();
  Response response;
  while (stream->Read(&response)) {
    if (response.has_report()) {
      *report = response.report();
      if (has_report != nullptr) *has_report = true;
    }
  }
  return stream->Finish();
}

inline VerifyCall Verify(pb::WatermarkService::Stub& stub, const std::string& token,
                         const std::vector<pb::VerifyRequest>& messages) {
  VerifyCall call;
  auto ctx = Context(token);
  call.status = StreamForReport(stub.Verify(ctx.get()).get(), messages, &call.report);
  return call;
}

inline VerifyCall VerifyBytes(pb::WatermarkService::Stub& stub, const std::string& token,
                              const std::string& asset_id, const std::string& bytes) {
  pb::VerifyHeader header;
  header.set_asset_id(asset_id);
  header.set_name("suspect.ply");
  return Verify(stub, token, UploadMessages<pb::VerifyRequest>(header, bytes));
}

struct IdentifyCall {
  grpc::Status status;
  pb::IdentifyReport report;
  bool has_report = false;
};

inline IdentifyCall Identify(pb::WatermarkService::Stub& stub, const std::string& token,
                             const std::vector<pb::IdentifyRequest>& messages) {
  IdentifyCall call;
  auto ctx = Context(token);
  call.status =
      StreamForReport(stub.Identify(ctx.get()).get(), messages, &call.report, &call.has_report);
  return call;
}

struct TraceCall {
  grpc::Status status;
  pb::TraceReport report;
};

inline TraceCall Trace(pb::WatermarkService::Stub& stub, const std::string& token,
                       const std::vector<pb::TraceRequest>& messages) {
  TraceCall call;
  auto ctx = Context(token);
  call.status = StreamForReport(stub.Trace(ctx.get()).get(), messages, &call.report);
  return call;
}

inline IdentifyCall IdentifyBytes(pb::WatermarkService::Stub& stub, const std::string& token,
                                  const std::string& bytes, uint32_t top_k = 0) {
  pb::IdentifyHeader header;
  header.set_name("found.ply");
  header.set_size_bytes(bytes.size());
  header.set_top_k(top_k);
  return Identify(stub, token, UploadMessages<pb::IdentifyRequest>(header, bytes));
}

}  // namespace pointmark::server::testing
