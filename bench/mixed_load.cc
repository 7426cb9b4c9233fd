// Mixed load generator (bench/load_test.sh; docs/load.md): C clients, each
// with its own connection, for D seconds; each loop picks Embed, Verify or
// ListAssets by a seeded weighted draw, and Embed/Verify pick a small
// (generated) or a medium (bunny.ply) cloud with equal odds.
//
//   mixed_load --server HOST:PORT [--token T] --medium bunny.ply
//              [--clients 50] [--duration 60] [--calls 0] [--mix 20:40:40]
//              [--clouds both|small|medium] [--small-points 8000] [--seed 1]
//              [--server-pid PID] [--upload-budget BYTES] [--workers N]
//              [--id-prefix load] [--csv FILE] [--fresh yes|no]
//
// The token is $POINTMARK_TOKEN unless --token is given (keep it out of ps); it
// must be allowed to call all three RPCs (admin). --calls N stops each client
// after N calls (0: only the duration counts). Calls started before the
// duration ends are waited for. --fresh yes: every load Embed sends a new
// generated surface of --small-points points (its own seed), so each one
// marks a new original, as an asset pipeline's uploads are; otherwise Embeds
// repeat the setup's clouds, and the server makes further copies of them,
// reusing their escrowed bases.
//
// Setup, one call at a time before the load: embeds each cloud in use (fixed
// external ids, so a rerun reuses them) and verifies each marked copy once;
// the Verify calls of the load then verify those copies against their assets.
// Load Embeds use a new external id each (PREFIX-CLIENT-N), so every one is
// marked. A Verify whose decision is not "present" counts as unexpected, and
// so does an Embed whose marked bytes are not all received.
//
// Status codes: OK is expected. RESOURCE_EXHAUSTED is expected only as the
// server's documented admission control (docs/api.md, "Limits and load"): its
// upload memory budget is full, or all max_streams stream slots are busy;
// then the client backs off before its next call: 100 ms doubling with each
// refusal in a row, at most 1.6 s, times a seeded factor in [0.5, 1.5). Any
// other code, including RESOURCE_EXHAUSTED for an upload or point limit and
// UNAVAILABLE (documented only for shutdown), is unexpected.
//
// With --server-pid, the server's VmRSS is sampled every 50 ms from
// /proc/PID/status, and the memory table compares the peak with
//   bound = idle VmRSS + upload budget + workers x single-call working set,
// where idle is VmRSS before setup and the single-call working set is the
// VmHWM after the sequential setup (one call at a time) minus idle.
//
// Prints Markdown: per call kind the calls, OK, admission refusals,
// unexpected codes, p50/p99/max latency of the OK calls (nearest rank) and
// OK calls per second; the status codes seen; the memory table.
// Exit status: 0 when nothing unexpected happened and the peak is within the
// bound, 1 otherwise, 2 on usage or setup errors.
#include <atomic>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "bench/stream_timing.h"
#include "pointmark/v1/admin.grpc.pb.h"

namespace {

namespace pb = pointmark::bench::pb;
using Clock = std::chrono::steady_clock;

enum Kind { kEmbed, kVerify, kList, kKinds };
constexpr const char* kKindName[kKinds] = {"Embed", "Verify", "ListAssets"};

struct Args {
  std::string server, token, medium, clouds = "both", id_prefix = "load", csv;
  int clients = 50, duration_s = 60, calls = 0, small_points = 8000, workers = 0;
  int weights[kKinds] = {20, 40, 40};
  uint32_t seed = 1;
  int server_pid = 0;
  uint64_t upload_budget = 0;
  bool fresh = false;
};

bool ParseMix(const std::string& text, int* weights) {
  int sum = 0;
  size_t at = 0;
  for (int k = 0; k < kKinds; ++k) {
    size_t end = text.find(':', at);
    if ((end == std::string::npos) != (k == kKinds - 1)) return false;
    weights[k] = std::atoi(text.substr(at, end - at).c_str());
    if (weights[k] < 0) return false;
    sum += weights[k];
    at = end + 1;
  }
  return sum > 0;
}

// --flag value pairs; false on an unknown flag, a missing value or a bad number.
bool ParseArgs(int argc, char** argv, Args* a) {
  std::string clients = std::to_string(a->clients), duration = std::to_string(a->duration_s),
              calls = "0", mix = "20:40:40", small = std::to_string(a->small_points), seed = "1",
              pid = "0", budget = "0", workers = "0", fresh = "no";
  const std::map<std::string, std::string*> flags = {
      {"--server", &a->server}, {"--token", &a->token},         {"--medium", &a->medium},
      {"--clients", &clients},  {"--duration", &duration},      {"--calls", &calls},
      {"--mix", &mix},          {"--clouds", &a->clouds},       {"--small-points", &small},
      {"--seed", &seed},        {"--server-pid", &pid},         {"--upload-budget", &budget},
      {"--workers", &workers},  {"--id-prefix", &a->id_prefix}, {"--csv", &a->csv},
      {"--fresh", &fresh},
  };
  if (argc % 2 == 0) return false;
  for (int i = 1; i + 1 < argc; i += 2) {
    auto it = flags.find(argv[i]);
    if (it == flags.end()) return false;
    *it->second = argv[i + 1];
  }
  a->clients = std::atoi(clients.c_str());
  a->duration_s = std::atoi(duration.c_str());
  a->calls = std::atoi(calls.c_str());
  a->small_points = std::atoi(small.c_str());
  a->seed = static_cast<uint32_t>(std::strtoul(seed.c_str(), nullptr, 10));
  a->server_pid = std::atoi(pid.c_str());
  a->upload_budget = std::strtoull(budget.c_str(), nullptr, 10);
  a->workers = std::atoi(workers.c_str());
  if (fresh != "yes" && fresh != "no") return false;
  a->fresh = fresh == "yes";
  const bool clouds_ok = a->clouds == "both" || a->clouds == "small" || a->clouds == "medium";
  return !a->server.empty() && !a->token.empty() && ParseMix(mix, a->weights) && clouds_ok &&
         (a->clouds == "small" || !a->medium.empty()) && a->clients >= 1 && a->duration_s >= 1 &&
         a->calls >= 0 && a->small_points >= 1680;  // 1680 = u*c*w of the default parameters
}

// `n` points of z = 0.15 sin(3x) cos(2y) on a jittered grid over [0,1]^2, as
// binary PLY: a smooth surface whose kNN graphs are well shaped.
std::string SurfacePly(int n, uint32_t seed) {
  std::string out = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(n) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  const int side = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  for (int i = 0; i < n; ++i) {
    const double x = (i % side + 0.5 + jitter(rng)) / side;
    const double y = (i / side + 0.5 + jitter(rng)) / side;
    const float xyz[3] = {static_cast<float>(x), static_cast<float>(y),
                          static_cast<float>(0.15 * std::sin(3 * x) * std::cos(2 * y))};
    out.append(reinterpret_cast<const char*>(xyz), sizeof xyz);  // little endian hosts only
  }
  return out;
}

struct Cloud {
  std::string name, bytes;
  std::string asset_id, marked;  // from the setup
};

// VmRSS and VmHWM of `pid` in kB; {-1, -1} when unreadable.
std::pair<long, long> ReadRss(int pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  long rss = -1, hwm = -1;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) rss = std::atol(line.c_str() + 6);
    if (line.rfind("VmHWM:", 0) == 0) hwm = std::atol(line.c_str() + 6);
  }
  return {rss, hwm};
}

pb::EmbedRequest EmbedHeader(const Cloud& cloud, const std::string& external_id) {
  pb::EmbedRequest header;
  header.mutable_header()->set_name(cloud.name);
  header.mutable_header()->set_external_id(external_id);
  header.mutable_header()->set_size_bytes(cloud.bytes.size());
  return header;
}

pb::VerifyRequest VerifyHeader(const Cloud& cloud) {
  pb::VerifyRequest header;
  header.mutable_header()->set_asset_id(cloud.asset_id);
  header.mutable_header()->set_name("marked-" + cloud.name);
  header.mutable_header()->set_size_bytes(cloud.marked.size());
  return header;
}

// Which of the server's documented admission-control refusals `s` is
// (server/memory_budget.cc, server/work_limiter.cc): "budget", "streams", or
// "" for anything else (other RESOURCE_EXHAUSTED causes are limits).
std::string AdmissionRefusal(const grpc::Status& s) {
  if (s.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) return "";
  if (s.error_message().find("upload memory budget") != std::string::npos) return "budget";
  if (s.error_message().find("slots are in use") != std::string::npos) return "streams";
  return "";
}

struct Sample {
  Kind kind = kList;
  int client = 0, cloud = -1;
  double start_ms = 0, latency_ms = 0;
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::string admission;  // an admission-control refusal: "budget" or "streams"
  std::string problem;    // why an OK call is still unexpected (wrong answer)
  std::string message;
};

std::string CodeName(grpc::StatusCode code) {
  static const char* names[] = {"OK",
                                "CANCELLED",
                                "UNKNOWN",
                                "INVALID_ARGUMENT",
                                "DEADLINE_EXCEEDED",
                                "NOT_FOUND",
                                "ALREADY_EXISTS",
                                "PERMISSION_DENIED",
                                "RESOURCE_EXHAUSTED",
                                "FAILED_PRECONDITION",
                                "ABORTED",
                                "OUT_OF_RANGE",
                                "UNIMPLEMENTED",
                                "INTERNAL",
                                "UNAVAILABLE",
                                "DATA_LOSS",
                                "UNAUTHENTICATED"};
  const int c = static_cast<int>(code);
  return c >= 0 && c < 17 ? names[c] : std::to_string(c);
}

// One call of `kind`; fills the sample's status, latency and problem.
void RunCall(Kind kind, const Cloud& cloud, pb::WatermarkService::Stub* watermark,
             pb::AssetService::Stub* assets, const std::string& token,
             const std::string& external_id, Sample* s) {
  grpc::Status status;
  if (kind == kEmbed) {
    pointmark::bench::StreamTiming t =
        pointmark::bench::TimeEmbed(watermark, token, EmbedHeader(cloud, external_id), cloud.bytes);
    status = t.status;
    s->latency_ms = t.total_ms;
    if (status.ok() && t.received_bytes != t.embed_result.marked_size_bytes()) {
      s->problem = "received " + std::to_string(t.received_bytes) + " of " +
                   std::to_string(t.embed_result.marked_size_bytes()) + " marked bytes";
    }
  } else if (kind == kVerify) {
    pointmark::bench::StreamTiming t =
        pointmark::bench::TimeVerify(watermark, token, VerifyHeader(cloud), cloud.marked);
    status = t.status;
    s->latency_ms = t.total_ms;
    if (status.ok() && t.verify_report.decision() != "present") {
      s->problem = "decision " + t.verify_report.decision() + " for the marked copy";
    }
  } else {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer " + token);
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(5));
    pb::ListAssetsRequest request;
    pb::ListAssetsResponse response;
    const auto start = Clock::now();
    status = assets->ListAssets(&context, request, &response);
    s->latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    if (status.ok() && response.assets_size() == 0) s->problem = "no assets listed";
  }
  s->code = status.error_code();
  s->message = status.error_message().substr(0, 160);
  s->admission = AdmissionRefusal(status);
}

// Setup of `cloud`: embeds it (external id PREFIX-setup-NAME; a rerun reuses
// the asset) keeping the asset id and the marked copy, then, if Verify is in
// the mix, verifies that copy once. False (and a message) on any failure.
bool SetUp(Cloud& cloud, pb::WatermarkService::Stub* watermark, const Args& args) {
  grpc::ClientContext context;
  context.AddMetadata("authorization", "Bearer " + args.token);
  auto stream = watermark->Embed(&context);
  bool sent = stream->Write(EmbedHeader(cloud, args.id_prefix + "-setup-" + cloud.name));
  for (size_t off = 0; sent && off < cloud.bytes.size(); off += pointmark::bench::kChunkBytes) {
    pb::EmbedRequest chunk;
    chunk.mutable_chunk()->set_data(cloud.bytes.substr(off, pointmark::bench::kChunkBytes));
    sent = stream->Write(chunk);
  }
  stream->WritesDone();
  pb::EmbedResponse response;
  while (stream->Read(&response)) {
    if (response.has_result()) cloud.asset_id = response.result().asset_id();
    if (response.has_chunk()) cloud.marked += response.chunk().data();
  }
  grpc::Status status = stream->Finish();
  if (!status.ok() || cloud.asset_id.empty() || cloud.marked.empty()) {
    std::cerr << "mixed_load: setup Embed of " << cloud.name << ": "
              << CodeName(status.error_code()) << " " << status.error_message() << "\n";
    return false;
  }
  if (args.weights[kVerify] == 0) return true;
  pointmark::bench::StreamTiming t =
      pointmark::bench::TimeVerify(watermark, args.token, VerifyHeader(cloud), cloud.marked);
  if (!t.status.ok() || t.verify_report.decision() != "present") {
    std::cerr << "mixed_load: setup Verify of " << cloud.name << ": "
              << CodeName(t.status.error_code()) << " " << t.status.error_message() << " "
              << t.verify_report.decision() << "\n";
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (const char* env = std::getenv("POINTMARK_TOKEN")) args.token = env;
  if (!ParseArgs(argc, argv, &args)) {
    std::cerr << "usage: mixed_load --server HOST:PORT --token T --medium CLOUD.ply "
                 "[--clients C] [--duration S] [--calls N] [--mix E:V:L] "
                 "[--clouds both|small|medium] [--small-points N] [--seed S] "
                 "[--server-pid PID] [--upload-budget BYTES] [--workers N] [--id-prefix P] "
                 "[--csv FILE] [--fresh yes|no]\n";
    return 2;
  }
  std::vector<Cloud> clouds;
  if (args.clouds != "medium") {
    clouds.push_back({"small-" + std::to_string(args.small_points) + ".ply",
                      SurfacePly(args.small_points, args.seed), "", ""});
  }
  if (args.clouds != "small") {
    std::optional<std::string> bytes = pointmark::bench::ReadFile(args.medium);
    if (!bytes) {
      std::cerr << "mixed_load: cannot read " << args.medium << "\n";
      return 2;
    }
    clouds.push_back({args.medium.substr(args.medium.rfind('/') + 1), std::move(*bytes), "", ""});
  }

  // ---- Setup: one call at a time, measuring the single-call working set.
  const auto idle = args.server_pid > 0 ? ReadRss(args.server_pid) : std::pair<long, long>{-1, -1};
  {
    auto stub = pb::WatermarkService::NewStub(pointmark::bench::OwnChannel(args.server));
    for (Cloud& cloud : clouds) {
      if (!SetUp(cloud, stub.get(), args)) return 2;
    }
  }
  const auto after_setup =
      args.server_pid > 0 ? ReadRss(args.server_pid) : std::pair<long, long>{-1, -1};

  // ---- Load.
  struct Client {
    std::unique_ptr<pb::WatermarkService::Stub> watermark;
    std::unique_ptr<pb::AssetService::Stub> assets;
  };
  std::vector<Client> stubs;
  for (int c = 0; c < args.clients; ++c) {
    auto channel = pointmark::bench::OwnChannel(args.server);
    // Connect up front so the first call does not pay the handshake.
    channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10));
    stubs.push_back({pb::WatermarkService::NewStub(channel), pb::AssetService::NewStub(channel)});
  }
  std::atomic<bool> sampling{true};
  std::atomic<long> peak_rss{-1};
  std::thread sampler;
  if (args.server_pid > 0) {
    sampler = std::thread([&] {
      while (sampling.load()) {
        long rss = ReadRss(args.server_pid).first;
        if (rss > peak_rss.load()) peak_rss.store(rss);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  std::mutex mu;
  std::vector<Sample> samples;
  const auto load_start = Clock::now();
  const auto load_end = load_start + std::chrono::seconds(args.duration_s);
  auto since = [&](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(t - load_start).count();
  };
  std::vector<std::thread> threads;
  for (int c = 0; c < args.clients; ++c) {
    threads.emplace_back([&, c] {
      std::mt19937 rng(args.seed * 1000003u + static_cast<uint32_t>(c));
      std::discrete_distribution<int> pick_kind(std::begin(args.weights), std::end(args.weights));
      std::uniform_int_distribution<int> pick_cloud(0, static_cast<int>(clouds.size()) - 1);
      std::uniform_real_distribution<double> jitter(0.5, 1.5);
      int refused_in_a_row = 0;
      for (int n = 0; (args.calls == 0 || n < args.calls) && Clock::now() < load_end; ++n) {
        Sample s;
        s.client = c;
        s.kind = static_cast<Kind>(pick_kind(rng));
        s.cloud = s.kind == kList ? -1 : pick_cloud(rng);
        s.start_ms = since(Clock::now());
        const std::string external_id =
            args.id_prefix + "-" + std::to_string(c) + "-" + std::to_string(n);
        // --fresh: a new surface per Embed, so every call marks a new
        // original (no further copy reusing an escrowed basis).
        Cloud fresh;
        if (args.fresh && s.kind == kEmbed) {
          fresh.name = "fresh.ply";
          fresh.bytes = SurfacePly(args.small_points, args.seed * 7919u + c * 100003u + n + 1);
        }
        RunCall(s.kind, args.fresh && s.kind == kEmbed ? fresh : clouds[std::max(s.cloud, 0)],
                stubs[c].watermark.get(), stubs[c].assets.get(), args.token, external_id, &s);
        refused_in_a_row = s.admission.empty() ? 0 : refused_in_a_row + 1;
        {
          std::lock_guard lock(mu);
          samples.push_back(std::move(s));
        }
        if (refused_in_a_row > 0) {
          const double ms = 100.0 * (1 << std::min(refused_in_a_row - 1, 4)) * jitter(rng);
          std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(ms));
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const double wall_s = since(Clock::now()) / 1000;
  sampling.store(false);
  if (sampler.joinable()) sampler.join();
  const auto at_end =
      args.server_pid > 0 ? ReadRss(args.server_pid) : std::pair<long, long>{-1, -1};

  // ---- Report.
  struct Row {
    int calls = 0, ok = 0, admission = 0, unexpected = 0;
    std::vector<double> latencies;
    std::map<std::string, int> codes;
  };
  Row rows[kKinds];
  std::map<std::string, int> unexpected;
  for (const Sample& s : samples) {
    Row& r = rows[s.kind];
    ++r.calls;
    ++r.codes[CodeName(s.code) + (s.admission.empty() ? "" : " (" + s.admission + ")")];
    if (s.code == grpc::StatusCode::OK && s.problem.empty()) {
      ++r.ok;
      r.latencies.push_back(s.latency_ms);
    } else if (!s.admission.empty()) {
      ++r.admission;
    } else {
      ++r.unexpected;
      ++unexpected[std::string(kKindName[s.kind]) + " " + CodeName(s.code) + " " +
                   (s.problem.empty() ? s.message : s.problem)];
    }
  }
  using pointmark::bench::Quantile;
  std::cout << "Load: " << args.clients << " clients x " << args.duration_s
            << " s, mix Embed:Verify:ListAssets = " << args.weights[kEmbed] << ":"
            << args.weights[kVerify] << ":" << args.weights[kList] << ", clouds";
  for (const Cloud& cloud : clouds)
    std::cout << " " << cloud.name << " (" << cloud.bytes.size() << " B)";
  std::cout << ", seed " << args.seed << "; wall " << std::fixed << std::setprecision(1) << wall_s
            << " s (the last calls started before " << args.duration_s << " s).\n\n";
  std::cout
      << "| call | calls | OK | refused (admission) | unexpected | p50 ms | p99 ms | max ms | "
         "OK /s |\n"
      << "|---|---|---|---|---|---|---|---|---|\n";
  int total_unexpected = 0;
  for (int k = 0; k < kKinds; ++k) {
    const Row& r = rows[k];
    total_unexpected += r.unexpected;
    std::cout << std::setprecision(0) << "| " << kKindName[k] << " | " << r.calls << " | " << r.ok
              << " | " << r.admission << " | " << r.unexpected << " | "
              << Quantile(r.latencies, 0.5) << " | " << Quantile(r.latencies, 0.99) << " | "
              << Quantile(r.latencies, 1.0) << " | " << std::setprecision(2)
              << static_cast<double>(r.ok) / wall_s << " |\n";
  }
  std::cout << "\nStatus codes:";
  for (int k = 0; k < kKinds; ++k) {
    std::cout << (k ? ";" : "") << " " << kKindName[k];
    for (const auto& [code, n] : rows[k].codes) std::cout << " " << code << " " << n;
  }
  std::cout << ". Unexpected: " << total_unexpected << ".\n";
  for (const auto& [what, n] : unexpected) std::cout << "- " << n << " x " << what << "\n";

  bool within = true;
  if (args.server_pid > 0) {
    const long working_set = after_setup.second - idle.first;
    const long budget_kb = static_cast<long>(args.upload_budget / 1024);
    const long bound = idle.first + budget_kb + args.workers * working_set;
    const long peak = std::max(at_end.second, peak_rss.load());
    within = peak <= bound;
    auto mb = [](long kb) { return std::to_string((kb + 512) / 1024); };
    std::cout << "\n| server idle VmRSS | VmHWM after the sequential setup | single-call working "
                 "set | upload budget | workers | bound = idle + budget + workers x working set "
                 "| peak VmRSS sampled (50 ms) | VmHWM at the end | within |\n"
              << "|---|---|---|---|---|---|---|---|---|\n"
              << "| " << mb(idle.first) << " MB | " << mb(after_setup.second) << " MB | "
              << mb(working_set) << " MB | " << mb(budget_kb) << " MB | " << args.workers << " | "
              << mb(bound) << " MB | " << mb(peak_rss.load()) << " MB | " << mb(at_end.second)
              << " MB | " << (within ? "yes" : "**no**") << " |\n";
  }
  if (!args.csv.empty()) {
    std::ofstream csv(args.csv);
    csv << "client,kind,cloud,start_ms,latency_ms,code,admission,problem\n";
    for (const Sample& s : samples) {
      csv << s.client << ',' << kKindName[s.kind] << ',' << s.cloud << ',' << s.start_ms << ','
          << s.latency_ms << ',' << CodeName(s.code) << ',' << s.admission << ',' << s.problem
          << '\n';
    }
  }
  return total_unexpected == 0 && within ? 0 : 1;
}
