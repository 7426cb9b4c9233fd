// Shared by the server benchmarks (embed_timeline.cc, verify_load.cc): one
// Embed or Verify stream, timed from the client. The upload is written from a
// second thread while this thread reads, so every server event (progress,
// result, report, chunk) is stamped when it arrives, not when it is read
// after the upload. The server's progress events mark its stage boundaries
// (docs/api.md: parse, patching, eigen, registration, mls, detect, store).
//
// Thread safety: each function is independent; a channel may be shared.
#pragma once

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "pointmark/v1/watermark.grpc.pb.h"

namespace pointmark::bench {

namespace pb = ::pointmark::v1;

inline constexpr size_t kChunkBytes = 1 << 20;  // what the real client sends

// Reads a whole file; nullopt if it cannot be read.
inline std::optional<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream buf;
  buf << in.rdbuf();
  if (!in && !in.eof()) return std::nullopt;
  return std::move(buf).str();
}

// One server event, stamped in milliseconds since the call started.
struct Event {
  double ms = 0;
  std::string stage;  // progress stage, or "result" / "report" / "chunk"
  double fraction = 0;
};

struct StreamTiming {
  grpc::Status status;
  double total_ms = 0;        // call start to Finish()
  double upload_done_ms = 0;  // WritesDone returned on the client
  std::vector<Event> events;
  uint64_t received_bytes = 0;  // chunk payloads (the marked cloud of an Embed)
  pb::EmbedResult embed_result;
  pb::VerifyReport verify_report;

  // Time of the first event of `stage` with fraction >= `at_least`; -1 if none.
  double First(const std::string& stage, double at_least = 0) const {
    for (const Event& e : events) {
      if (e.stage == stage && e.fraction >= at_least) return e.ms;
    }
    return -1;
  }
  // Time of the last event of `stage`; -1 if none.
  double Last(const std::string& stage) const {
    double t = -1;
    for (const Event& e : events) {
      if (e.stage == stage) t = e.ms;
    }
    return t;
  }
};

namespace internal {

template <typename Response>
void Stamp(const Response& r, double ms, StreamTiming* t);

template <>
inline void Stamp(const pb::EmbedResponse& r, double ms, StreamTiming* t) {
  if (r.has_progress()) {
    t->events.push_back({ms, r.progress().stage(), r.progress().fraction()});
  } else if (r.has_result()) {
    t->embed_result = r.result();
    t->events.push_back({ms, "result", 1});
  } else if (r.has_chunk()) {
    t->received_bytes += r.chunk().data().size();
    t->events.push_back({ms, "chunk", 1});
  }
}

template <>
inline void Stamp(const pb::VerifyResponse& r, double ms, StreamTiming* t) {
  if (r.has_progress()) {
    t->events.push_back({ms, r.progress().stage(), r.progress().fraction()});
  } else if (r.has_report()) {
    t->verify_report = r.report();
    t->events.push_back({ms, "report", 1});
  }
}

}  // namespace internal

// Runs one call: `open` starts the stream on `context`; `header` goes first,
// then `bytes` in kChunkBytes chunks. `Request` must have mutable_chunk().
template <typename Request, typename Response, typename Open>
StreamTiming TimeStream(const std::string& token, const Request& header, const std::string& bytes,
                        Open open) {
  using Clock = std::chrono::steady_clock;
  StreamTiming t;
  grpc::ClientContext context;
  context.AddMetadata("authorization", "Bearer " + token);
  const auto start = Clock::now();
  auto since = [&] {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  };
  std::unique_ptr<grpc::ClientReaderWriter<Request, Response>> stream = open(&context);
  std::thread uploader([&] {
    if (!stream->Write(header)) return;
    Request chunk;
    for (size_t off = 0; off < bytes.size(); off += kChunkBytes) {
      chunk.mutable_chunk()->set_data(bytes.substr(off, kChunkBytes));
      if (!stream->Write(chunk)) return;
    }
    stream->WritesDone();
    t.upload_done_ms = since();
  });
  Response response;
  while (stream->Read(&response)) internal::Stamp(response, since(), &t);
  uploader.join();
  t.status = stream->Finish();
  t.total_ms = since();
  return t;
}

inline StreamTiming TimeEmbed(pb::WatermarkService::Stub* stub, const std::string& token,
                              const pb::EmbedRequest& header, const std::string& bytes) {
  return TimeStream<pb::EmbedRequest, pb::EmbedResponse>(
      token, header, bytes, [&](grpc::ClientContext* c) { return stub->Embed(c); });
}

inline StreamTiming TimeVerify(pb::WatermarkService::Stub* stub, const std::string& token,
                               const pb::VerifyRequest& header, const std::string& bytes) {
  return TimeStream<pb::VerifyRequest, pb::VerifyResponse>(
      token, header, bytes, [&](grpc::ClientContext* c) { return stub->Verify(c); });
}

// A channel with its own connection (not shared with other channels to the
// same address through gRPC's global subchannel pool), as a separate client
// process would have.
inline std::shared_ptr<grpc::Channel> OwnChannel(const std::string& server) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  args.SetMaxReceiveMessageSize(256 << 20);
  return grpc::CreateCustomChannel(server, grpc::InsecureChannelCredentials(), args);
}

// The p-th quantile (0..1) of `v` by the nearest-rank rule; 0 for empty input.
inline double Quantile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  size_t rank = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));
  if (rank == 0) rank = 1;
  return v[std::min(rank, v.size()) - 1];
}

}  // namespace pointmark::bench
