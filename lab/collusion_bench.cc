#include "lab/collusion_bench.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <set>
#include <vector>

#include "core/extract/detection.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"
#include "core/watermark_bits.h"

namespace pointmark::lab {
namespace {

const SecretKey kOwnerKey = "collusion bench owner key";

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// The nonce of copy `i` in trial `t`: fixed, so that the tables repeat.
CopyNonce TrialNonce(int t, int i) {
  const Sha256Digest d = Sha256("collusion bench " + std::to_string(t) + " " + std::to_string(i));
  CopyNonce nonce{};
  std::copy(d.begin(), d.begin() + nonce.size(), nonce.begin());
  return nonce;
}

// p-values as log10, readable where they underflow.
std::string PValue(double log10_p) {
  if (log10_p > -4) return Fmt("%.3g", std::pow(10.0, log10_p));
  return "1e" + Fmt("%.0f", std::floor(log10_p));
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// What the copies' tests on one suspect gave, against who colluded.
struct SuspectResult {
  int colluders = 0, colluders_present = 0;
  int innocents = 0, innocents_accused = 0;
  int innocents_below_01 = 0;            // uncorrected p <= 0.01 (calibration)
  std::vector<double> colluder_log10_p;  // corrected
};

struct ScenarioTotals {
  int trials = 0, all_found = 0;
  SuspectResult sum;
  std::vector<double> colluder_log10_p;

  void Add(const SuspectResult& r) {
    ++trials;
    all_found += r.colluders_present == r.colluders;
    sum.colluders += r.colluders;
    sum.colluders_present += r.colluders_present;
    sum.innocents += r.innocents;
    sum.innocents_accused += r.innocents_accused;
    sum.innocents_below_01 += r.innocents_below_01;
    colluder_log10_p.insert(colluder_log10_p.end(), r.colluder_log10_p.begin(),
                            r.colluder_log10_p.end());
  }
};

class Bench {
 public:
  Bench(const CollusionBenchOptions& options, std::ostream& out, std::ostream& log)
      : options_(options), out_(out), log_(log) {}

  Status Run() {
    PM_RETURN_IF_ERROR(CheckOptions());
    PM_ASSIGN_OR_RETURN(CloudFile file, ReadCloudFile(options_.model));
    original_ = file.cloud();
    EmbedOptions first_options;
    first_options.threads = options_.threads;
    first_options.copy_nonce = TrialNonce(-1, 0);
    PM_ASSIGN_OR_RETURN(first_, Embed(original_, kOwnerKey, params_, first_options));
    verify_.registration = RegistrationMode::kNone;
    verify_.p_threshold = options_.p_threshold;
    verify_.threads = options_.threads;
    RankAlongAxis();

    const std::string name = options_.model.substr(options_.model.find_last_of('/') + 1);
    out_ << "## " << name << "\n\n"
         << original_.size() << " points, " << first_.record.patches.size()
         << " patches, default parameters (w = " << params_.bits << ", c = " << params_.chip_rate
         << ", u = " << params_.freq_usage << ", alpha = " << params_.strength << "). "
         << options_.copies << " copies per trial, each with its own nonce (the first copy's "
         << "bases reused); suspects in place (registration none); p-values corrected for the "
         << options_.copies << " copies tested; present when at most "
         << Fmt("%g", options_.p_threshold) << ".\n\n";

    std::vector<std::pair<std::string, ScenarioTotals>> scenarios = {
        {"2 colluders average", {}},
        {"3 colluders average", {}},
        {"2 colluders stitch halves", {}}};
    for (int t = 0; t < options_.trials; ++t) {
      PM_ASSIGN_OR_RETURN(std::vector<PointCloud> copies, MakeCopies(t));
      PM_ASSIGN_OR_RETURN(SuspectResult a2, Test(t, Average(copies, 2), {0, 1}));
      PM_ASSIGN_OR_RETURN(SuspectResult a3, Test(t, Average(copies, 3), {0, 1, 2}));
      PM_ASSIGN_OR_RETURN(SuspectResult st, Test(t, Stitch(copies, 2), {0, 1}));
      scenarios[0].second.Add(a2);
      scenarios[1].second.Add(a3);
      scenarios[2].second.Add(st);
      if ((t + 1) % 10 == 0)
        log_ << name << ": " << t + 1 << " of " << options_.trials << " trials\n";
    }
    out_ << "| scenario | trials | every colluder present | colluders present | median colluder p "
            "(corrected) | worst colluder p | innocent copies accused | innocent uncorrected p <= "
            "0.01 |\n|---|---|---|---|---|---|---|---|\n";
    for (const auto& [label, s] : scenarios) {
      const double worst = *std::max_element(s.colluder_log10_p.begin(), s.colluder_log10_p.end());
      out_ << "| " << label << " | " << s.trials << " | " << s.all_found << " of " << s.trials
           << " | " << s.sum.colluders_present << " of " << s.sum.colluders << " | "
           << PValue(Median(s.colluder_log10_p)) << " | " << PValue(worst) << " | "
           << s.sum.innocents_accused << " of " << s.sum.innocents << " | "
           << s.sum.innocents_below_01 << " of " << s.sum.innocents << " ("
           << Fmt("%.4f", static_cast<double>(s.sum.innocents_below_01) / s.sum.innocents)
           << ") |\n";
    }
    out_ << "\n";
    return Growth(name);
  }

 private:
  Status CheckOptions() const {
    if (options_.trials < 1 || options_.growth_trials < 0) {
      return InvalidArgument("trials must be >= 1 and growth trials >= 0");
    }
    if (options_.copies < 3 || options_.max_colluders < 2 || options_.max_colluders > 1000) {
      return InvalidArgument("need 3 or more copies and 2 <= max colluders <= 1000, got " +
                             std::to_string(options_.copies) + " copies and " +
                             std::to_string(options_.max_colluders) + " colluders");
    }
    if (!(options_.p_threshold > 0 && options_.p_threshold < 1)) {
      return InvalidArgument("p threshold must be in (0, 1)");
    }
    return Status::Ok();
  }

  // Each point's rank along the first principal axis, in [0, 1): stitching
  // k copies gives colluder j the slab of ranks [j/k, (j+1)/k).
  void RankAlongAxis() {
    const Eigen::Vector3d axis = first_.record.frame.axes.col(0);
    const int64_t n = original_.size();
    std::vector<std::pair<double, int64_t>> along(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) {
      along[i] = {(original_.positions.row(i).transpose() - first_.record.frame.centroid).dot(axis),
                  i};
    }
    std::sort(along.begin(), along.end());
    rank_.resize(static_cast<size_t>(n));
    for (int64_t r = 0; r < n; ++r) rank_[along[r].second] = static_cast<double>(r) / n;
  }

  Result<std::vector<PointCloud>> MakeCopies(int t) { return MakeCopies(t, options_.copies); }
  Result<std::vector<PointCloud>> MakeCopies(int t, int count) {
    EmbedOptions reuse;
    reuse.threads = options_.threads;
    reuse.layout = &first_.record.patches;
    reuse.basis_source = [this](size_t k) -> Result<PatchBasis> { return first_.record.bases[k]; };
    std::vector<PointCloud> copies;
    for (int i = 0; i < count; ++i) {
      reuse.copy_nonce = TrialNonce(t, i);
      PM_ASSIGN_OR_RETURN(EmbedResult copy, Embed(original_, kOwnerKey, params_, reuse));
      copies.push_back(std::move(copy.marked));
    }
    return copies;
  }

  static PointCloud Average(const std::vector<PointCloud>& copies, int k) {
    PointCloud out = copies[0];
    for (int i = 1; i < k; ++i) out.positions += copies[i].positions;
    out.positions /= static_cast<double>(k);
    return out;
  }

  // Slab j of the points (by rank along the first axis) from copy j, j < k.
  PointCloud Stitch(const std::vector<PointCloud>& copies, int k) const {
    PointCloud out = copies[0];
    for (int64_t i = 0; i < out.size(); ++i) {
      const int j = std::min(k - 1, static_cast<int>(rank_[i] * k));
      out.positions.row(i) = copies[j].positions.row(i);
    }
    return out;
  }

  // One extraction, then every copy of trial t tested on it.
  Result<SuspectResult> Test(int t, const PointCloud& suspect, const std::set<int>& colluders) {
    return Test(t, suspect, colluders, options_.copies);
  }
  Result<SuspectResult> Test(int t, const PointCloud& suspect, const std::set<int>& colluders,
                             int copies) {
    PM_ASSIGN_OR_RETURN(SuspectSpectra spectra,
                        ExtractSpectra(original_, first_.record, suspect, verify_));
    SuspectResult r;
    for (int i = 0; i < copies; ++i) {
      const VerifyReport report =
          Detect(spectra, params_, first_.record.frame, kOwnerKey, TrialNonce(t, i), verify_);
      const CorrectedPValue p = SidakCorrection(report.p_value, report.log10_p_value, copies);
      const bool present = p.p_value <= options_.p_threshold;
      if (colluders.contains(i)) {
        ++r.colluders;
        r.colluders_present += present;
        r.colluder_log10_p.push_back(p.log10_p_value);
      } else {
        ++r.innocents;
        r.innocents_accused += present;
        r.innocents_below_01 += report.p_value <= 0.01;
      }
    }
    return r;
  }

  // k colluders, averaging or stitching k slabs, for k = 2, 3, 4, 6, 8, 12,
  // ... up to max_colluders, among k + kGrowthInnocents copies: where
  // detection stops.
  static constexpr int kGrowthInnocents = 8;

  Status Growth(const std::string& name) {
    if (options_.growth_trials == 0) return Status::Ok();
    std::vector<int> ks;
    for (int k : {2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384, 512, 768, 1000}) {
      if (k <= options_.max_colluders) ks.push_back(k);
    }
    out_ << "More colluders: averaging k copies leaves each mark 1/k of its amplitude; "
            "stitching k slabs along the first principal axis leaves each colluder 1/k of the "
            "points (about "
         << first_.record.patches.size() << "/k of the " << first_.record.patches.size()
         << " patches). " << options_.growth_trials << " trials per k, each among k + "
         << kGrowthInnocents
         << " copies (the correction's N), trial numbers after the ones above.\n\n"
         << "| colluders k | how | trials | all k present | colluders present | median colluder "
            "p (corrected) | worst colluder p | innocent copies accused |\n"
            "|---|---|---|---|---|---|---|---|\n";
    int t = options_.trials;
    for (int k : ks) {
      for (bool stitch : {false, true}) {
        ScenarioTotals s;
        for (int g = 0; g < options_.growth_trials; ++g, ++t) {
          const int count = k + kGrowthInnocents;
          PM_ASSIGN_OR_RETURN(std::vector<PointCloud> copies, MakeCopies(t, count));
          std::set<int> colluders;
          for (int i = 0; i < k; ++i) colluders.insert(i);
          const PointCloud suspect = stitch ? Stitch(copies, k) : Average(copies, k);
          PM_ASSIGN_OR_RETURN(SuspectResult r, Test(t, suspect, colluders, count));
          s.Add(r);
        }
        const double worst =
            *std::max_element(s.colluder_log10_p.begin(), s.colluder_log10_p.end());
        out_ << "| " << k << " | " << (stitch ? "stitch" : "average") << " | " << s.trials << " | "
             << s.all_found << " of " << s.trials << " | " << s.sum.colluders_present << " of "
             << s.sum.colluders << " | " << PValue(Median(s.colluder_log10_p)) << " | "
             << PValue(worst) << " | " << s.sum.innocents_accused << " of " << s.sum.innocents
             << " |\n";
      }
      log_ << name << ": k = " << k << " done\n";
    }
    out_ << "\n";
    return Status::Ok();
  }

  const CollusionBenchOptions& options_;
  std::ostream& out_;
  std::ostream& log_;
  const WatermarkParams params_{};
  PointCloud original_;
  EmbedResult first_;
  VerifyOptions verify_;
  std::vector<double> rank_;
};

}  // namespace

Status RunCollusionBench(const CollusionBenchOptions& options, std::ostream& out,
                         std::ostream& log) {
  Bench bench(options, out, log);
  return bench.Run();
}

}  // namespace pointmark::lab
