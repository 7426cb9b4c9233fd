// `pointmark embed`, `pointmark verify`, `pointmark identify` and `pointmark trace`: the
// streaming calls.
//
// All upload the cloud in kChunkBytes chunks from a second thread (gRPC's
// synchronous bidi stream allows one writer and one reader at a time) while
// this thread reads progress events and the answer, so the server's progress
// and an early error arrive while the upload is still running.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>
#include <type_traits>

#include "client/command.h"
#include "client/file_transfer.h"
#include "client/interrupt.h"
#include "client/progress_reporter.h"
#include "client/proto_json.h"
#include "pointmark/v1/watermark.grpc.pb.h"

namespace pointmark::client {
namespace {

// A p-value as printed by the ostream, or 1eN from its log10 when it
// underflows a double (overwhelming evidence must not read as "0").
std::string FormatPValue(double p, double log10_p) {
  std::ostringstream out;
  if (p > 0 || log10_p == 0) {
    out << p;
  } else {
    out << "1e" << static_cast<long long>(std::floor(log10_p)) << " (below the smallest double)";
  }
  return out.str();
}

namespace fs = std::filesystem;
namespace pb = ::pointmark::v1;

// Sends `header`, then the file as chunks, then WritesDone. On a local read
// error it cancels the call instead, so the server can never take a truncated
// upload for a complete one. A failed Write means the server ended the call;
// Finish() then says why.
template <typename Request, typename Response>
void Upload(grpc::ClientReaderWriter<Request, Response>* stream, grpc::ClientContext* context,
            const Request& header, ChunkedFileReader* reader, ProgressReporter* progress,
            std::string* read_error) {
  if (!stream->Write(header)) return;
  Request request;
  std::string* data = request.mutable_chunk()->mutable_data();
  while (reader->Next(data, read_error)) {
    if (!stream->Write(request)) return;
    progress->UpdateBytes("upload", reader->bytes_read(), reader->size());
  }
  if (!read_error->empty()) {
    context->TryCancel();
    return;
  }
  stream->WritesDone();
}

void ShowServerProgress(const pb::Progress& p, ProgressReporter* progress) {
  // The client measures the upload itself, more finely than the server's events.
  if (p.stage() == "upload") return;
  progress->Update(p.stage(), p.fraction(), p.message());
}

void PrintJson(const nlohmann::ordered_json& doc) { std::cout << doc.dump(2) << "\n"; }

// What an upload call whose answer is one `report` message (Verify,
// Identify) ended with.
template <typename Report>
struct ReportCall {
  grpc::Status status;
  Report report;
  bool have_report = false;
  std::string read_error;  // the local file could not be read (the call was cancelled)
  bool interrupted = false;
};

// Opens the call's stream with `open(&context)`, uploads `header` and the
// file from a second thread, shows the server's progress and keeps its report.
template <typename Response, typename Request, typename Open>
auto RunReportCall(const Connection& conn, const Request& header, ChunkedFileReader* reader,
                   Open&& open) {
  grpc::ClientContext context;
  conn.Prepare(&context);
  CancelOnInterrupt interrupt(&context);
  ProgressReporter progress(conn.global().quiet);
  auto stream = open(&context);
  ReportCall<std::decay_t<decltype(Response().report())>> out;
  std::thread uploader(
      [&] { Upload(stream.get(), &context, header, reader, &progress, &out.read_error); });
  Response response;
  while (stream->Read(&response)) {
    if (response.has_progress()) ShowServerProgress(response.progress(), &progress);
    if (response.has_report()) {
      out.report = response.report();
      out.have_report = true;
    }
  }
  uploader.join();
  out.status = stream->Finish();
  progress.Clear();
  out.interrupted = interrupt.interrupted();
  return out;
}

// ---------------------------------------------------------------- embed

struct EmbedOptions {
  std::string file;
  std::string out;
  std::string name;         // default: the file's base name
  std::string external_id;  // default: none
  std::string recipient;
  std::string key;
  std::string format;
  uint32_t bits = 0, chip_rate = 0, freq_usage = 0, patch_size = 0, neighbors = 0;
  double strength = 0;
  std::string prng;
  bool colors = false;
};

int RunEmbed(const EmbedOptions& o, const Connection& conn) {
  std::error_code ec;
  if (fs::exists(o.out, ec) && fs::equivalent(o.file, o.out, ec)) {
    return ReportError(ExitCode::kUsage, "--out must not be the input file " + o.file);
  }
  std::unique_ptr<ChunkedFileReader> reader;
  if (auto err = ChunkedFileReader::Open(o.file, &reader)) {
    return ReportError(ExitCode::kInput, *err);
  }
  std::unique_ptr<AtomicOutputFile> out;
  if (auto err = AtomicOutputFile::Open(o.out, &out)) return ReportError(ExitCode::kInput, *err);

  pb::EmbedRequest header;
  pb::EmbedHeader* h = header.mutable_header();
  h->set_name(o.name.empty() ? fs::path(o.file).filename().string() : o.name);
  h->set_external_id(o.external_id);
  h->set_recipient(o.recipient);
  h->set_format(o.format);
  h->set_key_name(o.key);
  h->set_size_bytes(reader->size());
  pb::WatermarkParams* p = h->mutable_params();
  p->set_bits(o.bits);
  p->set_chip_rate(o.chip_rate);
  p->set_freq_usage(o.freq_usage);
  p->set_strength(o.strength);
  p->set_patch_size(o.patch_size);
  p->set_neighbors(o.neighbors);
  p->set_prng(o.prng);
  p->set_colors(o.colors);

  auto stub = pb::WatermarkService::NewStub(conn.channel());
  grpc::ClientContext context;
  conn.Prepare(&context);
  CancelOnInterrupt interrupt(&context);
  ProgressReporter progress(conn.global().quiet);
  auto stream = stub->Embed(&context);

  std::string read_error;
  std::thread uploader(
      [&] { Upload(stream.get(), &context, header, reader.get(), &progress, &read_error); });
  pb::EmbedResult result;
  bool have_result = false;
  std::string local_error;   // a failure of ours, reported with kInput
  std::string stream_error;  // the server broke the protocol, reported with kServer
  pb::EmbedResponse response;
  while (stream->Read(&response)) {
    if (response.has_progress()) {
      ShowServerProgress(response.progress(), &progress);
    } else if (response.has_result()) {
      result = response.result();
      have_result = true;
    } else if (response.has_chunk()) {
      if (!have_result) {
        stream_error = "server sent marked data before the result";
        context.TryCancel();
        break;
      }
      if (auto err = out->Append(response.chunk().data())) {
        local_error = *err;
        context.TryCancel();
        break;
      }
      progress.UpdateBytes("download", out->bytes_written(), result.marked_size_bytes());
    }
  }
  uploader.join();
  const grpc::Status status = stream->Finish();
  progress.Clear();

  if (interrupt.interrupted()) {
    return ReportError(ExitCode::kInterrupted, "interrupted; " + o.out + " was not written");
  }
  if (!read_error.empty()) return ReportError(ExitCode::kInput, read_error);
  if (!local_error.empty()) return ReportError(ExitCode::kInput, local_error);
  if (!stream_error.empty()) return ReportError(ExitCode::kServer, stream_error);
  if (!status.ok()) return ReportRpcError("embed", status, conn.config().server);
  if (!have_result) return ReportError(ExitCode::kServer, "server ended Embed without a result");
  if (result.marked_size_bytes() != 0 && out->bytes_written() != result.marked_size_bytes()) {
    return ReportError(ExitCode::kServer, "received " + std::to_string(out->bytes_written()) +
                                              " bytes of the marked cloud, the server announced " +
                                              std::to_string(result.marked_size_bytes()));
  }
  if (!result.marked_sha256().empty() && out->Sha256Hex() != result.marked_sha256()) {
    return ReportError(ExitCode::kServer,
                       "the marked cloud's SHA-256 does not match the server's; not written");
  }
  if (auto err = out->Commit()) return ReportError(ExitCode::kInput, *err);

  if (conn.global().json) {
    nlohmann::ordered_json doc = ToJson(result);
    doc["output"] = o.out;
    PrintJson(doc);
  } else {
    const auto& d = result.distortion();
    std::cout << "asset_id:   " << result.asset_id() << (result.reused() ? "  (reused)" : "")
              << "\n"
              << "output:     " << o.out << " (" << result.format() << ", " << out->bytes_written()
              << " bytes)\n"
              << "points:     " << result.points() << " in " << result.patches() << " patches\n"
              << "key:        " << result.key_name() << " v" << result.key_version() << "\n"
              << "params:     w=" << result.params().bits() << " c=" << result.params().chip_rate()
              << " u=" << result.params().freq_usage() << " alpha=" << result.params().strength()
              << " k=" << result.params().neighbors() << " prng=" << result.params().prng()
              << (result.params().colors() ? " colors" : "") << "\n"
              << "distortion: rms " << d.rms() << " (" << d.rms_fraction() * 100
              << "% of diagonal), max " << d.max() << " (" << d.max_fraction() * 100 << "%)\n"
              << "sha256:     " << result.marked_sha256() << "\n";
  }
  return ToInt(ExitCode::kOk);
}

void AddEmbed(CLI::App& app, Command* chosen) {
  auto o = std::make_shared<EmbedOptions>();
  CLI::App* cmd =
      app.add_subcommand("embed",
                         "Watermark a cloud (PLY, XYZ/TXT or PCD) and write the marked copy.\n"
                         "The server records the asset and its escrow; the asset id is printed.");
  cmd->add_option("FILE", o->file, "cloud to watermark")->required();
  cmd->add_option("--out,-o", o->out, "where to write the marked cloud (same format)")->required();
  cmd->add_option("--name", o->name, "display name (default: FILE's base name)");
  cmd->add_option("--external-id", o->external_id,
                  "idempotency key: the same id and bytes return the same asset (default: none)");
  cmd->add_option("--recipient", o->recipient, "who receives this marked copy");
  cmd->add_option("--key", o->key, "key to embed with (default: the server's \"default\")");
  cmd->add_option("--format", o->format, "ply, xyz or pcd (default: detected)");
  auto* params = "Watermark parameters (0 or unset = server default)";
  cmd->add_option("--bits", o->bits, "w: payload bits, 1..160 (default 56)")->group(params);
  cmd->add_option("--chip-rate", o->chip_rate, "c: chip rate (default 3)")->group(params);
  cmd->add_option("--freq-usage", o->freq_usage, "u: m = patch points / u (default 10)")
      ->group(params);
  cmd->add_option("--strength", o->strength, "alpha, fraction of bbox diagonal (default 0.0018)")
      ->group(params);
  cmd->add_option("--patch-size", o->patch_size, "target points per patch (default u*c*w)")
      ->group(params);
  cmd->add_option("--neighbors", o->neighbors, "k of the kNN graph, 6..12 (default 8)")
      ->group(params);
  cmd->add_option("--prng", o->prng, "\"keyed\" (default) or \"paper\"")->group(params);
  cmd->add_flag("--colors", o->colors, "also embed into RGB colors")->group(params);
  cmd->callback([o, chosen] { *chosen = [o](const Connection& c) { return RunEmbed(*o, c); }; });
}

// ---------------------------------------------------------------- verify

struct VerifyOptions {
  std::string file;
  std::string asset;
  std::string correspondences;
  std::string registration;
  std::string name;
  std::string format;
  double p_threshold = 0;
};

std::optional<std::string> ParseTriple(const nlohmann::ordered_json& v, const char* what,
                                       google::protobuf::RepeatedField<double>* out) {
  if (!v.is_array() || v.size() != 3) return std::string(what) + " must be [x, y, z]";
  for (const auto& x : v) {
    if (!x.is_number()) return std::string(what) + " must hold numbers";
    out->Add(x.get<double>());
  }
  return std::nullopt;
}

// JSON: [{"original": [x,y,z], "suspect": [x,y,z]}, ...]. Text: one pair per
// line, "ox oy oz sx sy sz", '#' starts a comment.
std::optional<std::string> ReadCorrespondences(const std::string& path, pb::VerifyHeader* h) {
  std::ifstream in(path);
  if (!in) return "cannot open correspondences file " + path + ": " + std::strerror(errno);
  std::stringstream text;
  text << in.rdbuf();
  const std::string s = text.str();
  const size_t first = s.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && s[first] == '[') {
    nlohmann::ordered_json doc = nlohmann::ordered_json::parse(s, nullptr, false);
    if (doc.is_discarded() || !doc.is_array()) return path + ": not a JSON array";
    for (size_t i = 0; i < doc.size(); ++i) {
      const auto& e = doc[i];
      const std::string where = path + ": entry " + std::to_string(i) + ": ";
      if (!e.is_object() || !e.contains("original") || !e.contains("suspect")) {
        return where + "needs \"original\" and \"suspect\"";
      }
      pb::Correspondence* c = h->add_correspondences();
      if (auto err = ParseTriple(e["original"], "original", c->mutable_original())) {
        return where + *err;
      }
      if (auto err = ParseTriple(e["suspect"], "suspect", c->mutable_suspect())) {
        return where + *err;
      }
    }
    return std::nullopt;
  }
  std::istringstream lines(s);
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    line = line.substr(0, line.find('#'));
    std::istringstream fields(line);
    std::vector<double> v;
    double x;
    while (fields >> x) v.push_back(x);
    if (!fields.eof()) return path + ": line " + std::to_string(number) + ": not a number";
    if (v.empty()) continue;
    if (v.size() != 6) {
      return path + ": line " + std::to_string(number) + ": expected 6 numbers, got " +
             std::to_string(v.size());
    }
    pb::Correspondence* c = h->add_correspondences();
    c->mutable_original()->Add(v.begin(), v.begin() + 3);
    c->mutable_suspect()->Add(v.begin() + 3, v.end());
  }
  return std::nullopt;
}

// The header Verify and Trace share, and the reader of the suspect's file;
// an exit code (after the message) when either cannot be made.
std::optional<int> PrepareVerifyUpload(const VerifyOptions& o, pb::VerifyHeader* h,
                                       std::unique_ptr<ChunkedFileReader>* reader) {
  if (!o.correspondences.empty()) {
    if (auto err = ReadCorrespondences(o.correspondences, h)) {
      return ReportError(ExitCode::kInput, *err);
    }
  }
  if (auto err = ChunkedFileReader::Open(o.file, reader)) {
    return ReportError(ExitCode::kInput, *err);
  }
  h->set_asset_id(o.asset);
  h->set_name(o.name.empty() ? fs::path(o.file).filename().string() : o.name);
  h->set_format(o.format);
  h->set_size_bytes((*reader)->size());
  // Correspondences are only used by affine registration; asking for them
  // and then not using them would be a silent surprise.
  h->set_registration(o.registration.empty() && !o.correspondences.empty() ? "affine"
                                                                           : o.registration);
  h->set_p_threshold(o.p_threshold);
  return std::nullopt;
}

int RunVerify(const VerifyOptions& o, const Connection& conn) {
  pb::VerifyRequest header;
  std::unique_ptr<ChunkedFileReader> reader;
  if (auto code = PrepareVerifyUpload(o, header.mutable_header(), &reader)) return *code;

  auto stub = pb::WatermarkService::NewStub(conn.channel());
  auto call = RunReportCall<pb::VerifyResponse>(
      conn, header, reader.get(), [&](grpc::ClientContext* c) { return stub->Verify(c); });
  if (call.interrupted) return ReportError(ExitCode::kInterrupted, "interrupted");
  if (!call.read_error.empty()) return ReportError(ExitCode::kInput, call.read_error);
  if (!call.status.ok()) return ReportRpcError("verify", call.status, conn.config().server);
  if (!call.have_report) {
    return ReportError(ExitCode::kServer, "server ended Verify without a report");
  }
  const pb::VerifyReport& report = call.report;

  if (conn.global().json) {
    PrintJson(ToJson(report));
  } else {
    std::cout << "decision:      " << report.decision() << "\n"
              << "p_value:       " << FormatPValue(report.p_value(), report.log10_p_value())
              << " (threshold " << report.p_threshold() << ", distribution-free bound "
              << report.p_value_bound() << ")\n"
              << "c_hat:         " << report.c_hat()
              << (report.paper_rule_present() ? " (> 0.75: present by the paper's rule)"
                                              : " (<= 0.75: absent by the paper's rule)")
              << "\n"
              << "patches:       " << report.patches_tested() << " tested\n"
              << "registration:  " << report.registration() << " (rms " << report.registration_rms()
              << ", overlap " << report.registration_overlap()
              << (report.registration_budget_exhausted() ? ", time budget hit" : "") << ")\n"
              << "asset_id:      " << report.asset_id() << "\n"
              << "claim_id:      " << report.claim_id() << "\n"
              << "suspect:       " << report.suspect_sha256() << "\n";
    if (!report.registration_note().empty()) {
      std::cout << "note:          " << report.registration_note() << "\n";
    }
    for (const std::string& note : report.notes()) std::cout << "note:          " << note << "\n";
  }
  if (report.decision() == "present") return ToInt(ExitCode::kOk);
  if (report.decision() == "absent") return ToInt(ExitCode::kNegative);
  return ReportError(ExitCode::kServer, "unexpected decision \"" + report.decision() + "\"");
}

void AddVerify(CLI::App& app, Command* chosen) {
  auto o = std::make_shared<VerifyOptions>();
  CLI::App* cmd = app.add_subcommand(
      "verify",
      "Test a suspect cloud for an asset's watermark; the server records a claim.\n"
      "Exits 0 when the watermark is present, 1 when absent.");
  cmd->add_option("FILE", o->file, "suspect cloud (PLY, XYZ/TXT or PCD)")->required();
  cmd->add_option("--asset", o->asset, "asset id printed by embed")->required();
  cmd->add_option("--registration", o->registration,
                  "auto (default), pca, global, icp, affine or none; affine when --correspondences "
                  "is given");
  cmd->add_option("--correspondences", o->correspondences,
                  "point pairs for affine registration (>= 4): JSON "
                  "[{\"original\":[x,y,z],\"suspect\":[x,y,z]}] or text lines "
                  "\"ox oy oz sx sy sz\"");
  cmd->add_option("--p-threshold", o->p_threshold, "decision threshold (default 1e-6)");
  cmd->add_option("--name", o->name, "suspect's name in the claim (default: FILE's base name)");
  cmd->add_option("--format", o->format, "ply, xyz or pcd (default: detected)");
  cmd->callback([o, chosen] { *chosen = [o](const Connection& c) { return RunVerify(*o, c); }; });
}

// ---------------------------------------------------------------- identify

struct IdentifyOptions {
  std::string file;
  std::string name;
  std::string format;
  uint32_t top = 0;
  double p_threshold = 0;
};

void PrintCandidate(int position, const pb::IdentifyCandidate& c) {
  std::cout << "  " << position << ". " << c.decision() << "  " << c.asset_id();
  if (!c.name().empty()) std::cout << " (" << c.name() << ")";
  if (c.tested()) {
    std::cout << "  p " << FormatPValue(c.p_value(), c.log10_p_value()) << " (uncorrected "
              << c.p_value_uncorrected() << ")  registration " << c.registration() << ", overlap "
              << c.registration_overlap()
              << (c.registration_budget_exhausted() ? " (time budget hit)" : "");
    if (!c.note().empty()) std::cout << "  (" << c.note() << ")";
  } else {
    std::cout << "  " << c.note();
  }
  std::cout << "  shape rank " << c.rank() << " (score " << c.rank_score() << ")\n";
}

int RunIdentify(const IdentifyOptions& o, const Connection& conn) {
  std::unique_ptr<ChunkedFileReader> reader;
  if (auto err = ChunkedFileReader::Open(o.file, &reader)) {
    return ReportError(ExitCode::kInput, *err);
  }
  pb::IdentifyRequest header;
  pb::IdentifyHeader* h = header.mutable_header();
  h->set_name(o.name.empty() ? fs::path(o.file).filename().string() : o.name);
  h->set_format(o.format);
  h->set_size_bytes(reader->size());
  h->set_top_k(o.top);
  h->set_p_threshold(o.p_threshold);

  auto stub = pb::WatermarkService::NewStub(conn.channel());
  auto call = RunReportCall<pb::IdentifyResponse>(
      conn, header, reader.get(), [&](grpc::ClientContext* c) { return stub->Identify(c); });
  if (call.interrupted) return ReportError(ExitCode::kInterrupted, "interrupted");
  if (!call.read_error.empty()) return ReportError(ExitCode::kInput, call.read_error);
  if (!call.status.ok()) return ReportRpcError("identify", call.status, conn.config().server);
  if (!call.have_report) {
    return ReportError(ExitCode::kServer, "server ended Identify without a report");
  }
  const pb::IdentifyReport& report = call.report;

  if (conn.global().json) {
    PrintJson(ToJson(report));
  } else {
    std::cout << "decision:      " << report.decision() << " (threshold " << report.p_threshold()
              << " on p-values corrected for " << report.assets_considered()
              << " assets considered, two tests each)\n";
    if (report.candidates_size() == 0) {
      std::cout << "candidates:    none\n";
    } else {
      std::cout << "candidates:    " << report.candidates_size() << ", best first\n";
      for (int i = 0; i < report.candidates_size(); ++i)
        PrintCandidate(i + 1, report.candidates(i));
    }
    std::cout << "claim_id:      " << (report.claim_id().empty() ? "none" : report.claim_id())
              << "\n"
              << "suspect:       " << report.suspect_sha256() << "\n";
    if (report.ranking_budget_exhausted()) {
      std::cout << "note:          the shape ranking hit its time budget: it may have missed "
                   "the source, and the result may depend on the server's speed\n";
    }
    for (const std::string& note : report.notes()) std::cout << "note:          " << note << "\n";
  }
  if (report.decision() == "present") return ToInt(ExitCode::kOk);
  if (report.decision() == "absent") return ToInt(ExitCode::kNegative);
  return ReportError(ExitCode::kServer, "unexpected decision \"" + report.decision() + "\"");
}

void AddIdentify(CLI::App& app, Command* chosen) {
  auto o = std::make_shared<IdentifyOptions>();
  CLI::App* cmd = app.add_subcommand(
      "identify",
      "Find which escrowed assets a suspect cloud may come from and test the best few\n"
      "for their watermarks; the server records one claim. Exits 0 when some candidate\n"
      "is present, 1 when none is.");
  cmd->add_option("FILE", o->file, "suspect cloud (PLY, XYZ/TXT or PCD)")->required();
  cmd->add_option("--top", o->top, "candidates to test, 1..20 (default 5)")
      ->check(CLI::Range(1, 20));
  cmd->add_option("--p-threshold", o->p_threshold,
                  "decision threshold on the corrected p-value (default 1e-6)");
  cmd->add_option("--name", o->name, "suspect's name in the claim (default: FILE's base name)");
  cmd->add_option("--format", o->format, "ply, xyz or pcd (default: detected)");
  cmd->callback([o, chosen] { *chosen = [o](const Connection& c) { return RunIdentify(*o, c); }; });
}

// ---------------------------------------------------------------- trace

void PrintCopy(int position, const pb::TracedCopy& c) {
  std::cout << "  " << position << ". " << (c.tested() ? c.decision() : "untested") << "  "
            << c.asset_id() << "  recipient "
            << (c.recipient().empty() ? "(none)" : "'" + c.recipient() + "'");
  if (c.tested()) {
    // The uncorrected value has no log10 on the wire: say when it underflowed.
    std::cout << "  p " << FormatPValue(c.p_value(), c.log10_p_value()) << " (uncorrected ";
    if (c.p_value_uncorrected() > 0) {
      std::cout << c.p_value_uncorrected();
    } else {
      std::cout << "below the smallest double";
    }
    std::cout << ")  c_hat " << c.c_hat() << ", pooled " << c.c_pooled();
  } else {
    std::cout << "  " << c.note();
  }
  std::cout << "\n";
}

int RunTrace(const VerifyOptions& o, const Connection& conn) {
  pb::TraceRequest header;
  std::unique_ptr<ChunkedFileReader> reader;
  if (auto code = PrepareVerifyUpload(o, header.mutable_header(), &reader)) return *code;

  auto stub = pb::WatermarkService::NewStub(conn.channel());
  auto call = RunReportCall<pb::TraceResponse>(
      conn, header, reader.get(), [&](grpc::ClientContext* c) { return stub->Trace(c); });
  if (call.interrupted) return ReportError(ExitCode::kInterrupted, "interrupted");
  if (!call.read_error.empty()) return ReportError(ExitCode::kInput, call.read_error);
  if (!call.status.ok()) return ReportRpcError("trace", call.status, conn.config().server);
  if (!call.have_report) {
    return ReportError(ExitCode::kServer, "server ended Trace without a report");
  }
  const pb::TraceReport& report = call.report;

  if (conn.global().json) {
    PrintJson(ToJson(report));
  } else {
    int present = 0;
    for (const pb::TracedCopy& c : report.copies()) present += c.decision() == "present";
    std::cout << "decision:      " << report.decision() << " (" << present << " of "
              << report.copies_tested() << " copies present; threshold " << report.p_threshold()
              << " on p-values corrected for " << report.copies_tested() << " copies)\n"
              << "source:        " << report.source() << "\n"
              << "copies:        " << report.copies_size() << ", most significant first\n";
    for (int i = 0; i < report.copies_size(); ++i) PrintCopy(i + 1, report.copies(i));
    std::cout << "registration:  " << report.registration() << " (rms " << report.registration_rms()
              << ", overlap " << report.registration_overlap() << ")\n"
              << "claim_id:      " << report.claim_id() << "\n"
              << "suspect:       " << report.suspect_sha256() << "\n";
    for (const std::string& note : report.notes()) std::cout << "note:          " << note << "\n";
  }
  if (report.decision() == "present") return ToInt(ExitCode::kOk);
  if (report.decision() == "absent") return ToInt(ExitCode::kNegative);
  return ReportError(ExitCode::kServer, "unexpected decision \"" + report.decision() + "\"");
}

void AddTrace(CLI::App& app, Command* chosen) {
  auto o = std::make_shared<VerifyOptions>();
  CLI::App* cmd = app.add_subcommand(
      "trace",
      "Find whose copy a suspect is: test it against every copy (one per embed) of the\n"
      "source of an asset; the server records one claim. Exits 0 when some copy is\n"
      "present, 1 when none is.");
  cmd->add_option("FILE", o->file, "suspect cloud (PLY, XYZ/TXT or PCD)")->required();
  cmd->add_option("--asset", o->asset, "any copy of the source (an asset id printed by embed)")
      ->required();
  cmd->add_option("--registration", o->registration,
                  "auto (default), pca, global, icp, affine or none; affine when --correspondences "
                  "is given");
  cmd->add_option("--correspondences", o->correspondences,
                  "point pairs for affine registration (>= 4), as for verify");
  cmd->add_option("--p-threshold", o->p_threshold,
                  "decision threshold on the corrected p-value (default 1e-6)");
  cmd->add_option("--name", o->name, "suspect's name in the claim (default: FILE's base name)");
  cmd->add_option("--format", o->format, "ply, xyz or pcd (default: detected)");
  cmd->callback([o, chosen] { *chosen = [o](const Connection& c) { return RunTrace(*o, c); }; });
}

}  // namespace

void AddWatermarkCommands(CLI::App& app, Command* chosen) {
  AddEmbed(app, chosen);
  AddVerify(app, chosen);
  AddIdentify(app, chosen);
  AddTrace(app, chosen);
}

}  // namespace pointmark::client
