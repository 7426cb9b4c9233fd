// pointmark-lab: the research CLI. Embeds, verifies and attacks clouds from
// files, without a server. Exit codes: 0 success (verify: present), 1 verify
// absent, 2 usage error, 3 input error, 4 internal error.
#include <malloc.h>
#include <sys/stat.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <future>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "core/attacks/attacks.h"
#include "core/io/cloud_io.h"
#include "core/record_io.h"
#include "core/report_json.h"
#include "core/watermark.h"
#include "lab/collusion_bench.h"
#include "lab/lab_io.h"
#include "lab/local_report.h"
#include "lab/robustness_bench.h"
#include "lab/wild_bench.h"

namespace pointmark::lab {
namespace {

constexpr int kExitAbsent = 1;
constexpr int kExitUsage = 2;
constexpr int kExitInput = 3;
constexpr int kExitInternal = 4;

int Fail(const Status& s) {
  std::cerr << "pointmark-lab: " << s.ToString() << "\n";
  switch (s.code()) {
    case StatusCode::kInvalidArgument:
    case StatusCode::kNotFound:
    case StatusCode::kDataLoss:
    case StatusCode::kResourceExhausted:
    case StatusCode::kFailedPrecondition:
      return kExitInput;
    default:
      return kExitInternal;
  }
}

// Progress on stderr: a line when each stage starts and ends, with elapsed time.
Progress StderrProgress(bool quiet) {
  Progress p;
  if (quiet) return p;
  auto start = std::chrono::steady_clock::now();
  auto seen = std::make_shared<std::set<std::string>>();
  auto mu = std::make_shared<std::mutex>();
  p.report = [start, seen, mu](std::string_view stage, double fraction) {
    std::lock_guard<std::mutex> lock(*mu);
    // One line when a stage starts and one when it ends.
    if (!seen->insert(std::string(stage) + (fraction >= 1 ? "/done" : "/start")).second) return;
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "[%6.2fs] %s %s\n", s, std::string(stage).c_str(),
                 fraction >= 1 ? "done" : "...");
  };
  return p;
}

struct EmbedArgs {
  std::string in, out, key_file, record;
  WatermarkParams params;
  std::string prng{PrngModeName(PrngMode::kKeyed)};
  bool json = false, quiet = false;
  int threads = 0;
};

int RunEmbed(const EmbedArgs& a) {
  auto key = ReadKeyFile(a.key_file);
  if (!key.ok()) return Fail(key.status());
  auto prng = ParsePrngMode(a.prng);
  if (!prng.ok()) return Fail(prng.status());
  WatermarkParams params = a.params;
  params.prng = *prng;
  auto file = ReadCloudFile(a.in);
  if (!file.ok()) return Fail(file.status());
  // Each basis is written into the record file at its final offset as soon as
  // its patch is done, so memory holds one basis per worker, not all, and
  // nothing is copied twice. The record is built under a temporary name and
  // renamed when complete.
  const std::string partial_path = a.record + ".partial";
  std::optional<RecordFileWriter> writer;
  EmbedOptions options;
  options.threads = a.threads;
  options.layout_sink = [&](const EmbedRecord& layout) -> Status {
    PM_ASSIGN_OR_RETURN(RecordFileWriter w, RecordFileWriter::Create(partial_path, layout));
    writer.emplace(std::move(w));
    return Status::Ok();
  };
  options.basis_sink = [&](size_t k, PatchBasis basis) { return writer->WriteBasis(k, basis); };
  // The features depend on the original alone: made beside the eigen stage,
  // whose tail leaves a core idle, and written only once the record is.
  // With --threads 1 everything runs on this one thread, features last.
  std::future<Result<std::string>> features =
      std::async(a.threads == 1 ? std::launch::deferred : std::launch::async,
                 [&cloud = file->cloud(), threads = a.threads] {
                   return SerializedFeaturesOf(cloud, threads);
                 });
  auto result = Embed(file->cloud(), *key, params, options, StderrProgress(a.quiet));
  Status s = result.status().WithContext(a.in);
  if (s.ok()) s = WriteCloud(a.out, result->marked, *file, /*same_order=*/true);
  int64_t record_bytes = 0;
  if (s.ok()) {
    Result<int64_t> size = writer->Finish(result->record);
    s = size.status();
    if (s.ok()) record_bytes = *size;
  }
  if (s.ok() && std::rename(partial_path.c_str(), a.record.c_str()) != 0) {
    s = Internal("cannot rename " + partial_path + " to " + a.record);
  }
  // Verifying a suspect in an unknown pose then pays only for its own
  // descriptors.
  Result<std::string> features_bytes = features.get();
  if (s.ok()) s = features_bytes.status().WithContext(FeaturesPath(a.record));
  if (s.ok()) s = WriteFeaturesFile(a.record, *features_bytes).WithContext(FeaturesPath(a.record));
  if (!s.ok()) {
    writer.reset();
    std::remove(partial_path.c_str());
    return Fail(s);
  }
  const Distortion& d = result->distortion;
  if (a.json) {
    nlohmann::json j = {{"points", file->cloud().size()},
                        {"patches", result->record.patches.size()},
                        {"params", ParamsToJson(params)},
                        {"distortion", DistortionToJson(d)},
                        {"record_bytes", record_bytes}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::printf(
        "marked %lld points in %zu patches: RMS displacement %.4g (%.4f %% of diagonal), max %.4g "
        "(%.4f %%)\n",
        static_cast<long long>(file->cloud().size()), result->record.patches.size(), d.rms,
        100 * d.rms_fraction, d.max, 100 * d.max_fraction);
  }
  return 0;
}

std::string FormatPValue(const VerifyReport& r) {
  char buf[48];
  if (r.p_value > 0) {
    std::snprintf(buf, sizeof buf, "%.3g", r.p_value);
  } else {
    std::snprintf(buf, sizeof buf, "1e%.0f", std::floor(r.log10_p_value));
  }
  return buf;
}

struct VerifyArgs {
  std::string original, record, key_file, suspect, correspondences;
  std::string registration{RegistrationModeName(RegistrationMode::kAuto)};
  double p_threshold = 1e-6;
  bool json = false, quiet = false, paper_resampling = false;
  int threads = 0;
  std::string report;  // --report FILE.html
};

int RunVerify(const VerifyArgs& a) {
  auto key = ReadKeyFile(a.key_file);
  if (!key.ok()) return Fail(key.status());
  auto mode = ParseRegistrationMode(a.registration);
  if (!mode.ok()) return Fail(mode.status());
  VerifyOptions options;
  options.registration = *mode;
  options.p_threshold = a.p_threshold;
  options.threads = a.threads;
  options.reference_resampling = !a.paper_resampling;
  if (!a.correspondences.empty()) {
    auto text = ReadFileToString(a.correspondences);
    if (!text.ok()) return Fail(text.status());
    auto pairs = ParseCorrespondences(*text);
    if (!pairs.ok()) return Fail(pairs.status().WithContext(a.correspondences));
    options.correspondences = std::move(*pairs);
  }
  // The record is parsed at once, but its checksum pass (SHA-256 of every
  // byte, 20 ms for the bunny's 30 MB) runs beside reading the clouds and
  // registering the suspect, which use only the record's header; the first
  // basis decoded, and the verdict, wait for it. Its bases stay in the file's
  // buffer, decoded one per worker. With --threads 1 all of it runs first,
  // on this thread.
  std::optional<FileBuffer> record_file;
  std::optional<RecordView> record;
  Status record_status;
  std::promise<void> record_parsed;
  std::shared_future<Status> checksum;
  const auto read_record = [&] {
    {
      // Set when this scope ends, by an exception too: the main thread waits
      // on it, and then finds `record` empty and asks the future.
      struct Parsed {
        std::promise<void>* promise;
        ~Parsed() { promise->set_value(); }
      } parsed{&record_parsed};
      Result<FileBuffer> file = FileBuffer::Read(a.record);
      if (!file.ok()) {
        record_status = file.status();
        return Status::Ok();
      }
      record_file.emplace(std::move(*file));
      Result<RecordView> view = ParseRecordViewUnverified(record_file->bytes());
      if (!view.ok()) {
        record_status = view.status().WithContext(a.record);
        return Status::Ok();
      }
      record.emplace(std::move(*view));
    }
    return CheckRecordChecksum(record_file->bytes()).WithContext(a.record);
  };
  checksum =
      std::async(a.threads == 1 ? std::launch::deferred : std::launch::async, read_record).share();
  if (a.threads == 1) checksum.wait();
  auto original = ReadCloudFile(a.original);
  auto suspect = original.ok() ? ReadCloudFile(a.suspect) : Result<CloudFile>(original.status());
  record_parsed.get_future().wait();
  // Errors in the order the inputs are named: record, original, suspect.
  if (!record_status.ok()) return Fail(record_status);
  if (!record) return Fail(checksum.get());  // the reader threw: get() rethrows it
  if (!original.ok() || !suspect.ok()) {
    if (!checksum.get().ok()) return Fail(checksum.get());
    // ReadCloudFile names the file in its errors.
    return Fail(!original.ok() ? original.status() : suspect.status());
  }
  auto features = ReadFeaturesFile(a.record);
  if (!features.ok()) {
    if (!checksum.get().ok()) return Fail(checksum.get());
    return Fail(features.status());
  }
  if (*features) options.original_features = &**features;
  if (!record->bases.empty()) {
    options.basis_source = [&](size_t k) -> Result<PatchBasis> {
      const std::shared_future<Status> mine = checksum;  // a copy per caller (thread)
      PM_RETURN_IF_ERROR(mine.get());
      Result<PatchBasis> basis = ParseRecordBasis(record->bases[k]);
      if (!basis.ok()) return basis.status().WithContext(a.record);
      return basis;
    };
  }
  auto report = Verify(original->cloud(), record->record, *key, suspect->cloud(), options,
                       StderrProgress(a.quiet));
  if (!checksum.get().ok()) return Fail(checksum.get());
  if (!report.ok()) return Fail(report.status());
  if (!a.report.empty()) {
    const Status written = lab::WriteLocalReport({.original_path = a.original,
                                                  .suspect_path = a.suspect,
                                                  .key_path = a.key_file,
                                                  .original = &original->cloud(),
                                                  .suspect = &suspect->cloud(),
                                                  .record = &record->record,
                                                  .report = &*report,
                                                  .p_threshold = a.p_threshold},
                                                 a.report);
    if (!written.ok()) return Fail(written.WithContext("--report"));
  }
  if (a.json) {
    std::cout << VerifyReportToJson(*report).dump(2) << "\n";
  } else {
    int missing = 0;
    for (const auto& p : report->patches) missing += p.missing;
    std::printf(
        "%s: p-value %s (threshold %.3g), C_hat %.3f (pooled bits %.3f), %d of %zu patches "
        "tested (%d missing), registration %s\n",
        report->present ? "PRESENT" : "ABSENT", FormatPValue(*report).c_str(), a.p_threshold,
        report->c_hat, report->c_pooled, report->patches_tested, report->patches.size(), missing,
        report->registration.c_str());
    if (!report->registration_note.empty()) {
      std::printf("note: %s\n", report->registration_note.c_str());
    }
  }
  return report->present ? 0 : kExitAbsent;
}

struct AttackArgs {
  std::string name, in, out;
  uint64_t seed = 1;
  std::vector<std::string> params;
};

// Re-embedding with other keys needs the embedder, so it lives here rather
// than in core/attacks: times=N further watermarks, keys derived from the seed.
Result<PointCloud> ReEmbed(const PointCloud& cloud,
                           const std::map<std::string, std::string>& params, uint64_t seed) {
  WatermarkParams p;
  int times = 1;
  for (const auto& [name, value] : params) {
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (end == value.c_str() || *end != '\0') {
      return InvalidArgument("attack \"reembed\": parameter " + name + " = '" + value +
                             "' is not a number");
    }
    if (name == "times")
      times = static_cast<int>(v);
    else if (name == "bits")
      p.bits = static_cast<int>(v);
    else if (name == "chip_rate")
      p.chip_rate = static_cast<int>(v);
    else if (name == "freq_usage")
      p.freq_usage = static_cast<int>(v);
    else if (name == "strength")
      p.strength = v;
    else
      return InvalidArgument("attack \"reembed\" has no parameter " + name);
  }
  if (times < 1 || times > 100)
    return InvalidArgument("attack \"reembed\": times must be in 1..100");
  PointCloud current = cloud;
  EmbedOptions options;
  options.paper_hash = true;  // deterministic by seed: only the keys vary
  for (int i = 0; i < times; ++i) {
    PM_ASSIGN_OR_RETURN(
        EmbedResult r,
        Embed(current, "reembed key " + std::to_string(seed) + "-" + std::to_string(i), p,
              options));
    current = std::move(r.marked);
  }
  return current;
}

int RunAttackCommand(const AttackArgs& a) {
  AttackSpec spec;
  spec.name = a.name;
  spec.seed = a.seed;
  for (const std::string& kv : a.params) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) {
      return Fail(InvalidArgument("parameter '" + kv + "' is not NAME=VALUE"));
    }
    spec.params[kv.substr(0, eq)] = kv.substr(eq + 1);
  }
  auto file = ReadCloudFile(a.in);
  if (!file.ok()) return Fail(file.status());
  auto attacked = a.name == "reembed" ? ReEmbed(file->cloud(), spec.params, spec.seed)
                                      : RunAttack(file->cloud(), spec, StderrProgress(false));
  if (!attacked.ok()) return Fail(attacked.status());
  // Attacks that move points but keep them in order keep every other property
  // (a changed point count always gets a fresh file, see WriteCloud).
  const bool same_order = a.name != "reorder";
  Status s = WriteCloud(a.out, *attacked, *file, same_order);
  if (!s.ok()) return Fail(s);
  std::fprintf(stderr, "%s: %lld -> %lld points\n", a.name.c_str(),
               static_cast<long long>(file->cloud().size()),
               static_cast<long long>(attacked->size()));
  return 0;
}

std::string AttackHelp() {
  std::string text = "Attacks (parameters as NAME=VALUE after --param):\n";
  for (const AttackInfo& info : ListAttacks()) {
    text += "  " + info.name + ": " + info.description + "\n";
    for (const AttackParam& p : info.params) {
      text += "      " + p.name + " (default " + p.default_value + "): " + p.description + "\n";
    }
  }
  text +=
      "  reembed: embed further watermarks with other keys (derived from the seed)\n"
      "      times (default 1): how many; bits, chip_rate, freq_usage, strength (defaults 56, 3, "
      "10, 0.0018)\n";
  return text;
}

void AddParamFlags(CLI::App* cmd, EmbedArgs* a) {
  WatermarkParams& p = a->params;
  cmd->add_option("--bits", p.bits, "watermark bits w, 1..160")->capture_default_str();
  cmd->add_option("--chip-rate", p.chip_rate, "chip rate c")->capture_default_str();
  cmd->add_option("--freq-usage", p.freq_usage, "frequency usage u: m = patch points / u")
      ->capture_default_str();
  cmd->add_option("--strength", p.strength, "alpha: modulation as a fraction of the bbox diagonal")
      ->capture_default_str();
  cmd->add_option("--patch-size", p.patch_size, "target patch size (0 = u*c*w)")
      ->capture_default_str();
  cmd->add_option("--neighbors", p.neighbors, "k of the kNN graph, 6..12")->capture_default_str();
  cmd->add_option("--prng", a->prng,
                  "sign generator: keyed (HMAC-SHA-256) or paper (RAN3 + CRC-32)")
      ->capture_default_str();
  cmd->add_flag("--colors", p.colors, "also embed into RGB colors");
  cmd->add_option("--color-strength", p.color_strength,
                  "color modulation as a fraction of the color range")
      ->capture_default_str();
}

// The command line as typed, for the bench tables: arguments with spaces or
// shell metacharacters single-quoted.
std::string CommandLine(int argc, char** argv) {
  std::string line;
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg.empty() || arg.find_first_of(" \t'\"$&|;<>()*?`\\") != std::string::npos) {
      std::string quoted = "'";
      for (char c : arg) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
      arg = quoted + "'";
    }
    line += (i ? " " : "") + arg;
  }
  return line;
}

}  // namespace

int Main(int argc, char** argv) {
  CLI::App app{
      "pointmark-lab: spectral watermarking of point clouds (Cotting et al. 2004), without a "
      "server"};
  app.require_subcommand(1);
  app.footer("Exit codes: 0 ok / present, 1 absent, 2 usage, 3 input error, 4 internal error.");

  EmbedArgs embed;
  auto* embed_cmd = app.add_subcommand(
      "embed", "embed a watermark; writes the marked cloud and the escrow record");
  embed_cmd->add_option("--in", embed.in, "original cloud (PLY, XYZ/TXT, PCD)")->required();
  embed_cmd->add_option("--out", embed.out, "marked cloud (same format as --in)")->required();
  embed_cmd->add_option("--key-file", embed.key_file, "secret key file (any bytes; see `keygen`)")
      ->required();
  embed_cmd
      ->add_option("--record", embed.record,
                   "escrow record to write (docs/record-format.md); registration features go to "
                   "RECORD.features")
      ->required();
  AddParamFlags(embed_cmd, &embed);
  embed_cmd->add_option("--threads", embed.threads, "worker threads (0 = all cores)");
  embed_cmd->add_flag("--json", embed.json, "print the result as JSON");
  embed_cmd->add_flag("--quiet", embed.quiet, "no progress on stderr");

  VerifyArgs verify;
  auto* verify_cmd = app.add_subcommand(
      "verify", "test a suspect cloud for the watermark (exit 0 present, 1 absent)");
  verify_cmd->add_option("--original", verify.original, "the original (unmarked) cloud")
      ->required();
  verify_cmd->add_option("--record", verify.record, "escrow record written by embed")->required();
  verify_cmd->add_option("--key-file", verify.key_file, "secret key file")->required();
  verify_cmd->add_option("--suspect", verify.suspect, "suspect cloud")->required();
  verify_cmd->add_option("--correspondences", verify.correspondences,
                         "file of >= 4 lines 'ox oy oz sx sy sz' (original point, suspect point)");
  verify_cmd->add_option("--registration", verify.registration, "auto|pca|global|icp|affine|none")
      ->capture_default_str();
  verify_cmd->add_option("--p-threshold", verify.p_threshold, "decide present when p-value <= this")
      ->capture_default_str();
  verify_cmd->add_option("--threads", verify.threads, "worker threads (0 = all cores)");
  verify_cmd->add_flag("--json", verify.json, "print the full report as JSON");
  verify_cmd->add_option("--report", verify.report,
                         "also write the claim report (HTML, unsigned: a local check, not "
                         "evidence; see docs/evidence.md)");
  verify_cmd->add_flag("--quiet", verify.quiet, "no progress on stderr");
  verify_cmd->add_flag("--paper-resampling", verify.paper_resampling,
                       "measure displacements against the original points (the paper), not the "
                       "original's own MLS surface (docs/method.md, extraction step 2)");

  AttackArgs attack;
  auto* attack_cmd = app.add_subcommand("attack", "apply an attack (deterministic by seed)");
  attack_cmd->add_option("name", attack.name, "attack name (see below)")->required();
  attack_cmd->add_option("--in", attack.in, "input cloud")->required();
  attack_cmd->add_option("--out", attack.out, "output cloud")->required();
  attack_cmd->add_option("--seed", attack.seed, "random seed")->capture_default_str();
  attack_cmd->add_option("--param,-p", attack.params, "NAME=VALUE, repeatable");
  attack_cmd->footer(AttackHelp());

  std::string keygen_out;
  auto* keygen_cmd = app.add_subcommand("keygen", "write a new 32-byte random secret key file");
  keygen_cmd->add_option("--out", keygen_out, "key file to create")->required();

  RobustnessBenchOptions bench;
  std::string bench_out;
  auto* bench_cmd = app.add_subcommand("bench", "benchmarks");
  bench_cmd->require_subcommand(1);
  auto* robustness_cmd =
      bench_cmd->add_subcommand("robustness", "regenerate the robustness tables on a model");
  robustness_cmd->add_option("--model", bench.model, "cloud to mark and attack")->required();
  robustness_cmd->add_option("--color-model", bench.color_model,
                             "optional colored cloud for the color section");
  robustness_cmd->add_option("--out", bench_out, "Markdown file to write (default: stdout)");
  robustness_cmd->add_option("--wrong-keys", bench.wrong_keys, "wrong-key trials")
      ->capture_default_str();
  robustness_cmd
      ->add_option("--reembed-trials", bench.reembed_trials,
                   "re-embedding trials, each with its own attacker keys (0 = skip)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  robustness_cmd
      ->add_option("--patch-trials", bench.patch_trials,
                   "trials of re-embedding against larger owner patches (0 = skip)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  robustness_cmd->add_option("--seed", bench.seed, "attack seed")->capture_default_str();
  robustness_cmd->add_flag("--paper-resampling", bench.paper_resampling,
                           "measure displacements against the original points (the paper), not "
                           "the original's own MLS surface");
  robustness_cmd->add_flag("!--no-sweeps", bench.sweeps, "skip the strongest-level sweeps");
  robustness_cmd->add_option("--threads", bench.threads, "worker threads (0 = all cores)");

  CollusionBenchOptions collusion;
  std::string collusion_out;
  auto* collusion_cmd = bench_cmd->add_subcommand(
      "collusion", "copies for many recipients, averaged or stitched by colluders: who is found");
  collusion_cmd->add_option("--model", collusion.model, "cloud to mark")->required();
  collusion_cmd->add_option("--trials", collusion.trials, "trials per scenario")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  collusion_cmd->add_option("--copies", collusion.copies, "copies per trial (recipients)")
      ->check(CLI::Range(3, 1000))
      ->capture_default_str();
  collusion_cmd
      ->add_option("--max-colluders", collusion.max_colluders,
                   "largest number of colluders (averaging, stitching) in the growth table")
      ->capture_default_str();
  collusion_cmd
      ->add_option("--growth-trials", collusion.growth_trials,
                   "trials per number of colluders (0 skips the growth table)")
      ->capture_default_str();
  collusion_cmd->add_option("--out", collusion_out, "Markdown file to write (default: stdout)");
  collusion_cmd->add_option("--threads", collusion.threads, "worker threads (0 = all cores)");

  WildBenchOptions wild;
  std::string wild_out;
  auto* wild_cmd = bench_cmd->add_subcommand(
      "wild",
      "suspects as found in the wild: crops, clutter, single views, combined and affine attacks "
      "in random poses, verified without correspondences");
  wild_cmd->add_option("--model", wild.model, "cloud to mark and attack")->required();
  wild_cmd->add_option("--seeds", wild.seeds, "seeds per attack class (1..N)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  wild_cmd->add_option("--out", wild_out, "Markdown file to write (default: stdout)");
  wild_cmd->add_option("--strength", wild.strength, "alpha of the one embedding, (0, 0.1]")
      ->capture_default_str();
  wild_cmd->add_option("--threads", wild.threads, "worker threads (0 = all cores)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }

  if (embed_cmd->parsed()) return RunEmbed(embed);
  if (verify_cmd->parsed()) return RunVerify(verify);
  if (attack_cmd->parsed()) return RunAttackCommand(attack);
  if (keygen_cmd->parsed()) {
    const Status s = WriteStringToFile(keygen_out, RandomBytes(32));
    if (!s.ok()) return Fail(s);
    // A key file is a secret: owner read/write only.
    if (::chmod(keygen_out.c_str(), S_IRUSR | S_IWUSR) != 0) {
      return Fail(Internal("cannot restrict permissions of " + keygen_out));
    }
    return 0;
  }
  if (robustness_cmd->parsed()) {
    std::ofstream file;
    if (!bench_out.empty()) {
      file.open(bench_out);
      if (!file) return Fail(InvalidArgument("cannot write " + bench_out));
    }
    const Status s = RunRobustnessBench(bench, bench_out.empty() ? std::cout : file, std::cerr);
    return s.ok() ? 0 : Fail(s);
  }
  if (collusion_cmd->parsed()) {
    std::ofstream file;
    if (!collusion_out.empty()) {
      file.open(collusion_out);
      if (!file) return Fail(InvalidArgument("cannot write " + collusion_out));
    }
    const Status s =
        RunCollusionBench(collusion, collusion_out.empty() ? std::cout : file, std::cerr);
    return s.ok() ? 0 : Fail(s);
  }
  if (wild_cmd->parsed()) {
    std::ofstream file;
    if (!wild_out.empty()) {
      file.open(wild_out);
      if (!file) return Fail(InvalidArgument("cannot write " + wild_out));
    }
    wild.command = CommandLine(argc, argv);
    const Status s = RunWildBench(wild, wild_out.empty() ? std::cout : file, std::cerr);
    return s.ok() ? 0 : Fail(s);
  }
  return kExitUsage;
}

}  // namespace pointmark::lab

int main(int argc, char** argv) {
  // pointmark runs BLAS on the calling thread only (core/blas_lapack.h); the
  // threaded OpenBLAS, opened at the first call, would otherwise start a pool
  // of threads that spin beside ours (a bunny verify took 0.18-0.20 s instead
  // of 0.14-0.15 s). A value the caller chose is kept.
  setenv("OPENBLAS_NUM_THREADS", "1", /*overwrite=*/0);
#ifdef __GLIBC__
  // glibc hands freed blocks above its (dynamic) mmap threshold back to the
  // kernel and trims the heap top, so every patch's temporaries (Lanczos
  // vectors, bases, products) are page-faulted in afresh; on the project's
  // VM a fault costs ~13 us, 5-20 % of embed's CPU (measured with the BLAS
  // and the earlier eigen solver). A one-shot CLI keeps its peak footprint
  // for reuse instead.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
  return pointmark::lab::Main(argc, argv);
}
