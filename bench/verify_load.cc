// Load generator: C concurrent clients, each with its own connection, each
// sending R Verify calls of one suspect file against one asset, back to back.
//
//   verify_load --server HOST:PORT [--token T] --asset ast_... --file marked.ply
//               [--clients 8] [--requests 10] [--registration auto] [--csv FILE]
//
// The token is $POINTMARK_TOKEN unless --token is given (keep it out of ps).
//
// Per request it records the status, the wall latency (stream open to
// Finish) and the wait before the server's "parse" 0 event, which it sends
// once it holds a WorkLimiter slot: under load the growth of that wait over a
// single client's is queueing for the server's workers. Prints a Markdown
// table: requests, failures (any non-OK status, listed by code), decisions,
// p50 / p99 / max latency (p99 by nearest rank: the max below 100 requests),
// p50 / p99 of the wait, p50 / max of the rest (latency - wait: upload,
// escrow reads, the work, the claim), throughput, wall time; then how many
// requests were served out of arrival order (overtaken at the WorkLimiter).
//
// Exit status: 0 when every request returned OK, 1 otherwise, 2 on usage errors.
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "bench/stream_timing.h"

namespace {

namespace pb = pointmark::bench::pb;

struct Args {
  std::string server, token, asset, file, registration, csv;
  int clients = 8, requests = 10;
};

// --flag value pairs; false on an unknown flag, a missing value or a bad count.
bool ParseArgs(int argc, char** argv, Args* a) {
  std::string clients = std::to_string(a->clients), requests = std::to_string(a->requests);
  const std::map<std::string, std::string*> flags = {
      {"--server", &a->server},
      {"--token", &a->token},
      {"--asset", &a->asset},
      {"--file", &a->file},
      {"--clients", &clients},
      {"--requests", &requests},
      {"--registration", &a->registration},
      {"--csv", &a->csv},
  };
  if (argc % 2 == 0) return false;
  for (int i = 1; i + 1 < argc; i += 2) {
    auto it = flags.find(argv[i]);
    if (it == flags.end()) return false;
    *it->second = argv[i + 1];
  }
  a->clients = std::atoi(clients.c_str());
  a->requests = std::atoi(requests.c_str());
  return !a->server.empty() && !a->token.empty() && !a->asset.empty() && !a->file.empty() &&
         a->clients >= 1 && a->requests >= 1;
}

struct Sample {
  int client = 0, index = 0;
  double start_ms = 0;  // since the load started
  double latency_ms = 0;
  double wait_ms = -1;  // upload received -> "parse" 0; -1 if either event is missing
  double arrived_ms = -1, served_ms = -1;  // the same two events, since the load started
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::string message, decision;
};

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (const char* env = std::getenv("POINTMARK_TOKEN")) args.token = env;
  if (!ParseArgs(argc, argv, &args)) {
    std::cerr << "usage: verify_load --server HOST:PORT --token T --asset ID --file SUSPECT "
                 "[--clients C] [--requests R] [--registration MODE] [--csv FILE]\n";
    return 2;
  }
  std::optional<std::string> bytes = pointmark::bench::ReadFile(args.file);
  if (!bytes) {
    std::cerr << "verify_load: cannot read " << args.file << "\n";
    return 2;
  }
  pb::VerifyRequest header;
  header.mutable_header()->set_asset_id(args.asset);
  header.mutable_header()->set_name(args.file.substr(args.file.rfind('/') + 1));
  header.mutable_header()->set_size_bytes(bytes->size());
  header.mutable_header()->set_registration(args.registration);

  using Clock = std::chrono::steady_clock;
  std::vector<std::unique_ptr<pb::WatermarkService::Stub>> stubs;
  for (int c = 0; c < args.clients; ++c) {
    auto channel = pointmark::bench::OwnChannel(args.server);
    // Connect up front so the first request does not pay the handshake.
    channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(10));
    stubs.push_back(pb::WatermarkService::NewStub(channel));
  }
  std::mutex mu;
  std::vector<Sample> samples;
  const auto load_start = Clock::now();
  auto since = [&](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(t - load_start).count();
  };
  std::vector<std::thread> threads;
  for (int c = 0; c < args.clients; ++c) {
    threads.emplace_back([&, c] {
      for (int r = 0; r < args.requests; ++r) {
        Sample s;
        s.client = c;
        s.index = r;
        s.start_ms = since(Clock::now());
        pointmark::bench::StreamTiming t =
            pointmark::bench::TimeVerify(stubs[c].get(), args.token, header, *bytes);
        s.latency_ms = t.total_ms;
        s.code = t.status.error_code();
        s.message = t.status.error_message();
        s.decision = t.verify_report.decision();
        double received = t.First("upload", 1), started = t.First("parse");
        if (received >= 0 && started >= 0) {
          s.wait_ms = started - received;
          s.arrived_ms = s.start_ms + received;
          s.served_ms = s.start_ms + started;
        }
        std::lock_guard lock(mu);
        samples.push_back(std::move(s));
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const double wall_s = since(Clock::now()) / 1000;

  std::vector<double> latencies, waits, services;
  std::map<std::string, int> failures, decisions;
  for (const Sample& s : samples) {
    if (s.code != grpc::StatusCode::OK) {
      ++failures[std::to_string(static_cast<int>(s.code)) + " " + s.message.substr(0, 80)];
      continue;
    }
    latencies.push_back(s.latency_ms);
    if (s.wait_ms >= 0) {
      waits.push_back(s.wait_ms);
      services.push_back(s.latency_ms - s.wait_ms);
    }
    ++decisions[s.decision];
  }
  if (!args.csv.empty()) {
    std::ofstream csv(args.csv);
    csv << "client,index,start_ms,latency_ms,wait_ms,arrived_ms,served_ms,code,decision\n";
    for (const Sample& s : samples) {
      csv << s.client << ',' << s.index << ',' << s.start_ms << ',' << s.latency_ms << ','
          << s.wait_ms << ',' << s.arrived_ms << ',' << s.served_ms << ','
          << static_cast<int>(s.code) << ',' << s.decision << '\n';
    }
  }
  // A request is overtaken when one that reached the server kOrderSlackMs or
  // more after it got a worker before it; a FIFO queue would give none.
  constexpr double kOrderSlackMs = 20;
  int overtaken = 0, timed = 0, most_overtakes = 0;
  for (const Sample& a : samples) {
    if (a.served_ms < 0) continue;
    ++timed;
    int by = 0;
    for (const Sample& b : samples) {
      if (b.served_ms >= 0 && b.arrived_ms >= a.arrived_ms + kOrderSlackMs &&
          b.served_ms < a.served_ms)
        ++by;
    }
    overtaken += by > 0;
    most_overtakes = std::max(most_overtakes, by);
  }
  int failed = 0;
  for (const auto& [what, n] : failures) failed += n;
  std::string decided;
  for (const auto& [what, n] : decisions)
    decided += (decided.empty() ? "" : ", ") + what + " " + std::to_string(n);
  using pointmark::bench::Quantile;
  std::cout << std::fixed << std::setprecision(0)
            << "| clients x requests | failed | decisions | p50 ms | p99 ms | max ms | "
               "wait p50 ms | wait p99 ms | rest p50 ms | rest max ms | throughput /s | wall s |\n"
            << "|---|---|---|---|---|---|---|---|---|---|---|---|\n"
            << "| " << args.clients << " x " << args.requests << " | " << failed << " | " << decided
            << " | " << Quantile(latencies, 0.5) << " | " << Quantile(latencies, 0.99) << " | "
            << Quantile(latencies, 1.0) << " | " << Quantile(waits, 0.5) << " | "
            << Quantile(waits, 0.99) << " | " << Quantile(services, 0.5) << " | "
            << Quantile(services, 1.0) << " | " << std::setprecision(2)
            << static_cast<double>(latencies.size()) / wall_s << " | " << std::setprecision(1)
            << wall_s << " |\n";
  std::cout << "\nService order: " << overtaken << " of " << timed
            << " requests were overtaken (one that reached the server >= " << kOrderSlackMs
            << " ms later got a worker first; FIFO would give 0); the most overtaken one was"
            << " passed by " << most_overtakes << ".\n";
  for (const auto& [what, n] : failures) std::cerr << "verify_load: " << n << " x " << what << "\n";
  return failed == 0 ? 0 : 1;
}
