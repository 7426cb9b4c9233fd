// Where the time of one Embed goes, from the server's own stage events.
//
//   embed_timeline --server HOST:PORT [--token T] --file bunny.ply --id-prefix run [--runs 3]
//
// The token is $POINTMARK_TOKEN unless --token is given (keep it out of ps).
//
// Each run embeds FILE with a distinct external id (PREFIX-<i>) and default
// parameters, then prints a Markdown table of the median phase durations. The
// phases are the gaps between the server's first event of each stage as they
// arrive at the client (one loopback hop, well under a millisecond):
//
//   upload     call start -> server's "upload" 1 (all bytes received)
//   pre-work   -> "parse" 0: SHA-256 of the input, key read, WorkLimiter wait
//   parse      -> "patching" 0
//   patching   -> "patching" 1: PCA patch split
//   eigen      -> "eigen" 1: per patch the basis, the modulation, and the
//                 fsync'ed cache blob write (core's basis_sink)
//   serialize  -> "store" 0: distortion, the marked file's bytes
//   blobs      -> "store" 0.5: original, marked and record blobs (fsync each)
//   sqlite     -> "store" 1: the asset, cache rows and audit entry transaction
//   result     -> the result message
//   download   -> the last chunk of the marked cloud
//   finish     -> the stream's OK
//
// Exit status: 0 when every run succeeded, 1 otherwise (the error is printed).
#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "bench/stream_timing.h"

namespace {

using pointmark::bench::StreamTiming;

struct Args {
  std::string server, token, file, id_prefix = "embed-timeline";
  int runs = 3;
};

// --flag value pairs; false on an unknown flag, a missing value or a bad count.
bool ParseArgs(int argc, char** argv, Args* a) {
  std::string runs = std::to_string(a->runs);
  const std::map<std::string, std::string*> flags = {
      {"--server", &a->server},       {"--token", &a->token}, {"--file", &a->file},
      {"--id-prefix", &a->id_prefix}, {"--runs", &runs},
  };
  if (argc % 2 == 0) return false;
  for (int i = 1; i + 1 < argc; i += 2) {
    auto it = flags.find(argv[i]);
    if (it == flags.end()) return false;
    *it->second = argv[i + 1];
  }
  a->runs = std::atoi(runs.c_str());
  return !a->server.empty() && !a->token.empty() && !a->file.empty() && a->runs >= 1;
}

// Phase name -> duration in ms for one run; phases whose events are missing
// are left out (their time falls into the next phase present).
std::vector<std::pair<std::string, double>> Phases(const StreamTiming& t) {
  struct Mark {
    const char* phase;
    double ms;
  };
  const std::vector<Mark> marks = {
      {"upload", t.First("upload", 1)}, {"pre-work", t.First("parse")},
      {"parse", t.First("patching")},   {"patching", t.First("patching", 1)},
      {"eigen", t.First("eigen", 1)},   {"serialize", t.First("store")},
      {"blobs", t.First("store", 0.5)}, {"sqlite", t.First("store", 1)},
      {"result", t.First("result")},    {"download", t.Last("chunk")},
      {"finish", t.total_ms},
  };
  std::vector<std::pair<std::string, double>> out;
  double prev = 0;
  for (const Mark& m : marks) {
    if (m.ms < 0) continue;
    out.emplace_back(m.phase, m.ms - prev);
    prev = m.ms;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  namespace pb = pointmark::bench::pb;
  Args args;
  if (const char* env = std::getenv("POINTMARK_TOKEN")) args.token = env;
  if (!ParseArgs(argc, argv, &args)) {
    std::cerr << "usage: embed_timeline --server HOST:PORT --token T --file CLOUD "
                 "[--id-prefix P] [--runs N]\n";
    return 2;
  }
  std::optional<std::string> bytes = pointmark::bench::ReadFile(args.file);
  if (!bytes) {
    std::cerr << "embed_timeline: cannot read " << args.file << "\n";
    return 2;
  }
  auto stub = pb::WatermarkService::NewStub(pointmark::bench::OwnChannel(args.server));

  std::vector<std::string> order;
  std::map<std::string, std::vector<double>> samples;
  std::vector<double> totals;
  for (int run = 0; run < args.runs; ++run) {
    pb::EmbedRequest header;
    header.mutable_header()->set_name(args.file.substr(args.file.rfind('/') + 1));
    header.mutable_header()->set_external_id(args.id_prefix + "-" + std::to_string(run));
    header.mutable_header()->set_size_bytes(bytes->size());
    StreamTiming t = pointmark::bench::TimeEmbed(stub.get(), args.token, header, *bytes);
    if (!t.status.ok()) {
      std::cerr << "embed_timeline: run " << run << ": " << t.status.error_code() << " "
                << t.status.error_message() << "\n";
      return 1;
    }
    if (t.received_bytes != t.embed_result.marked_size_bytes()) {
      std::cerr << "embed_timeline: run " << run << ": received " << t.received_bytes
                << " bytes, announced " << t.embed_result.marked_size_bytes() << "\n";
      return 1;
    }
    for (const auto& [phase, ms] : Phases(t)) {
      if (!samples.count(phase)) order.push_back(phase);
      samples[phase].push_back(ms);
    }
    totals.push_back(t.total_ms);
  }
  const double total = pointmark::bench::Quantile(totals, 0.5);
  std::cout << "| phase (server events) | ms, median of " << args.runs << " | share |\n"
            << "|---|---|---|\n"
            << std::fixed << std::setprecision(1);
  for (const std::string& phase : order) {
    double ms = pointmark::bench::Quantile(samples[phase], 0.5);
    std::cout << "| " << phase << " | " << ms << " | " << std::setprecision(0) << 100 * ms / total
              << " % |\n"
              << std::setprecision(1);
  }
  std::cout << "| **total (one gRPC call, no process start)** | " << total << " | |\n";
  return 0;
}
