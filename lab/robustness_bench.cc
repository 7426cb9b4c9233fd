#include "lab/robustness_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <sstream>
#include <tuple>
#include <vector>

#include "core/attacks/attacks.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"

namespace pointmark::lab {
namespace {

constexpr char kOwnerKey[] = "robustness bench owner key";

// Strength whose RMS displacement is 0.097 % of the diagonal: RMS is
// alpha * sqrt(3 / u) * l, and the issue caps it at 0.1 %.
double StrengthFor(int freq_usage) { return 0.00097 * std::sqrt(freq_usage / 3.0); }

WatermarkParams ParamSet(int bits, int chip_rate, int freq_usage) {
  WatermarkParams p;
  p.bits = bits;
  p.chip_rate = chip_rate;
  p.freq_usage = freq_usage;
  p.strength = StrengthFor(freq_usage);
  return p;
}

std::string Label(const WatermarkParams& p) {
  return std::to_string(p.bits) + "/" + std::to_string(p.chip_rate) + "/" +
         std::to_string(p.freq_usage);
}

std::string Fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// "lo-hi" printed with `f`, or one number when both print the same.
std::string Span(const char* f, double lo, double hi) {
  return Fmt(f, lo) == Fmt(f, hi) ? Fmt(f, lo) : Fmt(f, lo) + "-" + Fmt(f, hi);
}
std::string Span(const char* f, const std::vector<double>& v) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return Span(f, *lo, *hi);
}

std::string PValue(double p) { return p < 1e-300 ? "< 1e-300" : Fmt("%.2g", p); }
std::string PValue(double p, double log10_p) {
  return p > 0 ? Fmt("%.2g", p) : "1e" + Fmt("%.0f", std::floor(log10_p));
}
std::string PValue(const VerifyReport& r) { return PValue(r.p_value, r.log10_p_value); }

double MeanCorrelation(const VerifyReport& r) {
  double sum = 0;
  int n = 0;
  for (const auto& p : r.patches) {
    if (p.missing) continue;
    sum += p.correlation;
    ++n;
  }
  return n ? sum / n : 0;
}

// Median of a non-empty list (mean of the middle two for an even count).
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : (v[h - 1] + v[h]) / 2;
}

// What one verification of a re-embedded copy gave, for the trial statistics.
struct TrialOutcome {
  double c_hat = 0;
  double p_value = 1;
  double log10_p_value = 0;
  bool present = false;
  double mean_correlation = 0;
  double c_pooled = 0;  // bits decoded from the counters pooled over patches
};

// What a set of trials gave, as the trial tables print it.
struct TrialSummary {
  size_t trials = 0;
  int perfect = 0;         // trials with C_hat = 1.0
  int pooled_perfect = 0;  // trials with c_pooled = 1.0
  int present = 0;         // trials decided present
  double median_c_hat = 0, min_c_hat = 0;
  double mean_c = 0;   // mean over trials of the mean per-patch correlation
  TrialOutcome worst;  // the trial with the largest p-value
};

TrialSummary Summarize(const std::vector<TrialOutcome>& outcomes) {
  TrialSummary s;
  s.trials = outcomes.size();
  s.worst = outcomes.front();
  std::vector<double> c_hats;
  for (const TrialOutcome& x : outcomes) {
    c_hats.push_back(x.c_hat);
    s.perfect += x.c_hat == 1.0;
    s.pooled_perfect += x.c_pooled == 1.0;
    s.present += x.present;
    s.mean_c += x.mean_correlation / static_cast<double>(outcomes.size());
    if (x.log10_p_value > s.worst.log10_p_value) s.worst = x;
  }
  s.median_c_hat = Median(c_hats);
  s.min_c_hat = *std::min_element(c_hats.begin(), c_hats.end());
  return s;
}

// The full-overlap model of n further equal-strength marks: each adds
// +-alpha l to every one of the owner's coefficients, so a bit with K chips
// decodes with probability Phi(sqrt(K / n)). Bit i of a patch with m
// coefficients gets K = floor(m / w) chips, plus one when i < m mod w.
struct ModelPrediction {
  double mean_c = 0;     // expected mean per-patch correlation
  double p_perfect = 0;  // chance that at least one patch decodes every bit
};

ModelPrediction FullOverlapModel(const std::vector<int>& m_per_patch, int bits, int n) {
  ModelPrediction model;
  double none_perfect = 1;
  for (int m : m_per_patch) {
    double all_right = 1;
    for (int bit = 0; bit < bits; ++bit) {
      const int k = m / bits + (bit < m % bits ? 1 : 0);
      const double q = 0.5 * std::erfc(-std::sqrt(static_cast<double>(k) / n) / std::sqrt(2.0));
      all_right *= q;
      model.mean_c += q / bits / static_cast<double>(m_per_patch.size());
    }
    none_perfect *= 1 - all_right;
  }
  model.p_perfect = 1 - none_perfect;
  return model;
}

class Bench {
 public:
  Bench(const RobustnessBenchOptions& options, std::ostream& out, std::ostream& log)
      : options_(options), out_(out), log_(log) {}

  Status Run() {
    PM_ASSIGN_OR_RETURN(CloudFile file, ReadCloudFile(options_.model));
    model_ = file.cloud();
    const BoundingBox box = ComputeBoundingBox(model_.positions);
    out_ << "## " << options_.model.substr(options_.model.find_last_of('/') + 1) << "\n\n";
    out_ << model_.size() << " points, bounding-box diagonal " << Fmt("%.4g", box.Diagonal())
         << ". Owner key fixed; attack seed " << options_.seed
         << ". Strength alpha = 0.00097 * sqrt(u/3) "
         << "(RMS displacement 0.097 % of the diagonal by alpha * sqrt(3/u) * l).\n\n";
    PM_RETURN_IF_ERROR(Distortions());
    PM_RETURN_IF_ERROR(PaperTable());
    if (options_.reembed_trials > 0) PM_RETURN_IF_ERROR(ReembedTrials());
    if (options_.patch_trials > 0) PM_RETURN_IF_ERROR(PatchSizeTrials());
    if (options_.sweeps) PM_RETURN_IF_ERROR(Sweeps());
    if (!options_.color_model.empty()) PM_RETURN_IF_ERROR(Colors());
    return Status::Ok();
  }

 private:
  Result<const EmbedResult*> Marked(const WatermarkParams& p) {
    const std::string label = Label(p);
    auto it = marked_.find(label);
    if (it != marked_.end()) return &it->second;
    log_ << "embedding " << label << " ...\n";
    const auto start = std::chrono::steady_clock::now();
    EmbedOptions eo;
    eo.threads = options_.threads;
    eo.copy_nonce = CopyNonce{};  // a fixed copy: the tables repeat run to run
    PM_ASSIGN_OR_RETURN(EmbedResult r, Embed(model_, kOwnerKey, p, eo));
    embed_seconds_[label] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return &marked_.emplace(label, std::move(r)).first->second;
  }

  Result<VerifyReport> Check(const EmbedResult& marked, const PointCloud& suspect,
                             const std::string& key = kOwnerKey, VerifyOptions vo = {}) {
    vo.threads = options_.threads;
    vo.reference_resampling = !options_.paper_resampling;
    return Verify(model_, marked.record, key, suspect, vo);
  }

  // Embeds further marks with `other` one after another on `owner`'s marked
  // cloud, keys "<key_prefix>other owner i" (i = 0, 1, ...), and verifies the
  // owner's mark after each of `counts` (ascending): one report per count.
  Result<std::vector<VerifyReport>> ReembedChain(const EmbedResult& owner,
                                                 const WatermarkParams& other,
                                                 const std::string& key_prefix,
                                                 const std::vector<int>& counts) {
    EmbedOptions eo;
    eo.threads = options_.threads;
    eo.copy_nonce = CopyNonce{};  // a fixed copy: the tables repeat run to run
    std::vector<VerifyReport> reports;
    PointCloud current = owner.marked;
    int done = 0;
    for (int count : counts) {
      for (; done < count; ++done) {
        const std::string key = key_prefix + "other owner " + std::to_string(done);
        PM_ASSIGN_OR_RETURN(EmbedResult again, Embed(current, key, other, eo));
        current = std::move(again.marked);
      }
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(owner, current));
      log_ << key_prefix << count << " further: C_hat " << r.c_hat << " p " << PValue(r) << "\n";
      reports.push_back(std::move(r));
    }
    return reports;
  }

  // Calls ReembedChain and keeps what the trial tables print.
  Result<std::vector<TrialOutcome>> ReembedTrial(const EmbedResult& owner,
                                                 const WatermarkParams& other,
                                                 const std::string& key_prefix,
                                                 const std::vector<int>& counts) {
    PM_ASSIGN_OR_RETURN(std::vector<VerifyReport> reports,
                        ReembedChain(owner, other, key_prefix, counts));
    std::vector<TrialOutcome> outcomes;
    for (const VerifyReport& r : reports) {
      outcomes.push_back(
          {r.c_hat, r.p_value, r.log10_p_value, r.present, MeanCorrelation(r), r.c_pooled});
    }
    return outcomes;
  }

  Status Distortions() {
    out_ << "### Distortion of the marked models\n\n";
    out_ << "| bits w / c / u | alpha | patches | RMS displacement (% of diagonal) | max "
            "displacement (% of diagonal) | embed time (s) |\n";
    out_ << "|---|---|---|---|---|---|\n";
    for (auto p :
         {ParamSet(56, 3, 10), ParamSet(16, 3, 20), ParamSet(16, 3, 60), ParamSet(32, 3, 10)}) {
      PM_ASSIGN_OR_RETURN(const EmbedResult* m, Marked(p));
      out_ << "| " << Label(p) << " | " << Fmt("%.5f", p.strength) << " | "
           << m->record.patches.size() << " | " << Fmt("%.4f", 100 * m->distortion.rms_fraction)
           << " | " << Fmt("%.4f", 100 * m->distortion.max_fraction) << " | "
           << Fmt("%.2f", embed_seconds_[Label(p)]) << " |\n";
    }
    out_ << "\n";
    return Status::Ok();
  }

  void Row(const std::string& attack, const WatermarkParams& p, const std::string& paper,
           const VerifyReport& r, const std::string& note = "") {
    int missing = 0;
    for (const auto& patch : r.patches) missing += patch.missing;
    out_ << "| " << attack << " | " << Label(p) << " | " << paper << " | " << Fmt("%.3f", r.c_hat)
         << " | " << PValue(r) << " | " << (r.present ? "present" : "absent") << " | "
         << r.patches_tested << "/" << r.patches.size() << " | " << Fmt("%.3f", MeanCorrelation(r))
         << " | " << r.registration << " | " << note << " |\n";
    log_ << attack << ": " << (r.present ? "present" : "absent") << " C_hat " << r.c_hat << " p "
         << r.p_value << "\n";
  }

  // Verifies an attacked copy of `marked` and writes its table row.
  Status AttackRow(const std::string& attack, const EmbedResult& marked, const WatermarkParams& p,
                   const std::string& paper, Result<PointCloud> attacked) {
    if (!attacked.ok()) return attacked.status().WithContext(attack);
    PM_ASSIGN_OR_RETURN(VerifyReport r, Check(marked, *attacked));
    Row(attack, p, paper, r);
    return Status::Ok();
  }

  // Correspondences a person would click: 7 well-spread original points and
  // where they land on the suspect, with a picking error of 0.1 % of the diagonal.
  std::vector<Correspondence> Clicks(const AffineOptions& affine, uint64_t seed) {
    std::mt19937_64 rng(seed);
    const double jitter = 0.001 * ComputeBoundingBox(model_.positions).Diagonal();
    std::vector<Correspondence> pairs;
    const Eigen::Index n = model_.size();
    for (int i = 0; i < 7; ++i) {
      const Eigen::Index idx = static_cast<Eigen::Index>((rng() % static_cast<uint64_t>(n)));
      Correspondence c;
      c.original = model_.positions.row(idx).transpose();
      Eigen::Vector3d noise;
      for (int d = 0; d < 3; ++d)
        noise(d) = jitter * ((static_cast<double>(rng() >> 11) * 0x1.0p-53) * 2 - 1);
      c.suspect = affine.linear * c.original + affine.translation + noise;
      pairs.push_back(c);
    }
    return pairs;
  }

  Status PaperTable() {
    out_ << "### The paper's table\n\n";
    out_ << "Decision on the p-value (present when p <= 1e-6). Patches: tested / total (a patch is "
            "tested when some of "
            "its points found suspect surface nearby). Mean C: mean per-patch correlation over "
            "tested patches.\n\n";
    out_ << "| attack | w / c / u | paper C_hat | C_hat | p-value | decision | patches | mean C | "
            "registration | notes |\n";
    out_ << "|---|---|---|---|---|---|---|---|---|---|\n";
    const WatermarkParams p56 = ParamSet(56, 3, 10), p16 = ParamSet(16, 3, 20),
                          p16n = ParamSet(16, 3, 60), p32 = ParamSet(32, 3, 10);
    PM_ASSIGN_OR_RETURN(const EmbedResult* m56, Marked(p56));
    PM_ASSIGN_OR_RETURN(VerifyReport none, Check(*m56, m56->marked));
    Row("none (completeness)", p56, "1.0", none);

    PM_ASSIGN_OR_RETURN(VerifyReport unmarked, Check(*m56, model_));
    Row("unmarked original (soundness)", p56, "-", unmarked);
    {
      int present = 0;
      double mean_c = 0, max_c = 0, min_p = 1;
      for (int t = 0; t < options_.wrong_keys; ++t) {
        PM_ASSIGN_OR_RETURN(VerifyReport r,
                            Check(*m56, m56->marked, "wrong key " + std::to_string(t)));
        present += r.present;
        mean_c += MeanCorrelation(r) / options_.wrong_keys;
        max_c = std::max(max_c, r.c_hat);
        min_p = std::min(min_p, r.p_value);
      }
      out_ << "| wrong key (soundness), " << options_.wrong_keys << " keys | " << Label(p56)
           << " | 0.55 | max " << Fmt("%.3f", max_c) << " | min " << PValue(min_p) << " | "
           << (options_.wrong_keys - present) << "/" << options_.wrong_keys << " absent | - | "
           << Fmt("%.3f", mean_c) << " | auto | mean over keys |\n";
    }

    PM_ASSIGN_OR_RETURN(const EmbedResult* m16, Marked(p16));
    // Further watermarks by others: with the product's default parameters
    // (what a pirate running pointmark gets), and with exactly ours.
    for (const auto& [label, other] :
         {std::pair{std::string("default 56/3/10"), ParamSet(56, 3, 10)},
          std::pair{std::string("same 16/3/20"), p16}}) {
      const std::vector<int> counts = {1, 5, 10};
      PM_ASSIGN_OR_RETURN(std::vector<VerifyReport> reports, ReembedChain(*m16, other, "", counts));
      for (size_t c = 0; c < counts.size(); ++c) {
        Row(std::to_string(counts[c]) + " further embedding(s), other keys, " + label +
                " parameters",
            p16, "1.0", reports[c]);
      }
    }

    PM_ASSIGN_OR_RETURN(const EmbedResult* m16n, Marked(p16n));
    const uint64_t seed = options_.seed;
    PM_RETURN_IF_ERROR(AttackRow(
        "uniform noise, intensity 0.002 (max displacement 0.2 % of max extent)", *m16n, p16n,
        "0.93", AddUniformNoise(m16n->marked, NoiseOptions{.intensity = 0.002, .seed = seed})));
    PM_RETURN_IF_ERROR(
        AttackRow("50 % point removal", *m56, p56, "1.0",
                  RemoveRandomPoints(m56->marked, RemovalOptions{.percent = 50, .seed = seed})));
    ResampleOptions resample;
    resample.seed = seed;
    PM_RETURN_IF_ERROR(AttackRow("resampling (every point replaced)", *m56, p56, "1.0",
                                 ResampleSurface(m56->marked, resample)));
    HalfSpaceCropOptions half;
    half.percent = 50;
    PM_RETURN_IF_ERROR(AttackRow("cropping to half (half-space, +x)", *m56, p56, "1.0",
                                 CropHalfSpace(m56->marked, half)));
    {
      PM_ASSIGN_OR_RETURN(AffineOptions affine, RandomAffine(options_.seed, 0.15));
      affine.translation =
          Eigen::Vector3d(0.3, -0.2, 0.1) * ComputeBoundingBox(model_.positions).Diagonal();
      PM_ASSIGN_OR_RETURN(PointCloud attacked, ApplyAffine(m16->marked, affine));
      VerifyOptions vo;
      vo.registration = RegistrationMode::kAffine;
      vo.correspondences = Clicks(affine, options_.seed);
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(*m16, attacked, kOwnerKey, vo));
      Row("affine (magnitude 0.15), 7 user correspondences", p16, "1.0", r,
          "affine LSQ + affine ICP");
    }
    {
      PM_ASSIGN_OR_RETURN(const EmbedResult* m32, Marked(p32));
      RemovalOptions ro;
      ro.percent = 25;
      ro.seed = options_.seed;
      PM_ASSIGN_OR_RETURN(PointCloud a1, RemoveRandomPoints(m32->marked, ro));
      HalfSpaceCropOptions co;
      co.percent = 20;
      PM_ASSIGN_OR_RETURN(PointCloud a2, CropHalfSpace(a1, co));
      NoiseOptions no;
      no.intensity = 0.002;
      no.seed = options_.seed + 1;
      PM_ASSIGN_OR_RETURN(PointCloud a3, AddUniformNoise(a2, no));
      PM_ASSIGN_OR_RETURN(AffineOptions affine, RandomAffine(options_.seed + 2, 0.1));
      PM_ASSIGN_OR_RETURN(PointCloud attacked, ApplyAffine(a3, affine));
      VerifyOptions vo;
      vo.registration = RegistrationMode::kAffine;
      vo.correspondences = Clicks(affine, options_.seed + 3);
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(*m32, attacked, kOwnerKey, vo));
      Row("combined: keep 75 %, crop 20 %, noise 0.002, affine 0.1", p32, "0.94", r,
          "7 correspondences");
    }
    {
      SimilarityOptions so;
      so.seed = options_.seed;
      so.scale = 1.7;
      so.translation = Eigen::Vector3d(1, 2, 3);
      PM_ASSIGN_OR_RETURN(PointCloud attacked, ApplySimilarity(m56->marked, so));
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(*m56, attacked));
      Row("similarity (random rotation, scale 1.7, translation), automatic", p56, "1.0 (PCA)", r);
    }
    {
      ShuffleOptions so;
      so.seed = options_.seed;
      PM_ASSIGN_OR_RETURN(PointCloud attacked, ShufflePoints(m56->marked, so));
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(*m56, attacked));
      Row("reordering (random permutation)", p56, "-", r);
    }
    out_ << "\n";
    return Status::Ok();
  }

  // The paper's re-embedding rows repeated with `reembed_trials` independent
  // attacker key sets, so that C_hat = 1.0 shows as a rate rather than one draw.
  Status ReembedTrials() {
    const int trials = options_.reembed_trials;
    const WatermarkParams p16 = ParamSet(16, 3, 20);
    PM_ASSIGN_OR_RETURN(const EmbedResult* m16, Marked(p16));
    struct Group {
      std::string params;
      double scale;  // attackers' strength as a multiple of ParamSet's
      WatermarkParams other;
    };
    std::vector<Group> groups;
    for (const auto& [params, scale, other] :
         {std::tuple{"default 56/3/10", 1.0, ParamSet(56, 3, 10)},
          std::tuple{"same 16/3/20", 1.0, p16}, std::tuple{"same 16/3/20", 0.5, p16},
          std::tuple{"same 16/3/20", 0.25, p16}}) {
      Group g{params, scale, other};
      g.other.strength *= scale;
      groups.push_back(g);
    }
    const std::vector<int> counts = {1, 5, 10};
    // outcomes[group][count index] holds one entry per trial.
    std::vector<std::vector<std::vector<TrialOutcome>>> outcomes(
        groups.size(), std::vector<std::vector<TrialOutcome>>(counts.size()));
    for (int t = 0; t < trials; ++t) {
      for (size_t g = 0; g < groups.size(); ++g) {
        log_ << groups[g].params << " x" << groups[g].scale << ":\n";
        PM_ASSIGN_OR_RETURN(
            std::vector<TrialOutcome> chain,
            ReembedTrial(*m16, groups[g].other, "trial " + std::to_string(t) + " ", counts));
        for (size_t c = 0; c < counts.size(); ++c) outcomes[g][c].push_back(chain[c]);
      }
    }

    out_ << "### Re-embedding over independent key sets\n\n";
    out_ << "The owner marks with " << Label(p16) << " (alpha " << Fmt("%.5f", p16.strength)
         << "); then n further watermarks are embedded one after another, with keys "
            "\"trial t other owner i\" (i = 0..n-1), and the result is verified against the "
            "owner's mark. "
         << trials << " trials (t = 0.." << trials - 1
         << "); in a given trial every attacker group uses the same keys. Strength: the "
            "attackers' alpha as a multiple of the bench's alpha for their parameters (1 = equal "
            "RMS displacement, 0.097 % of the diagonal). Worst p: the largest p-value over the "
            "trials. Mean C: mean over trials of the mean per-patch correlation. c_pooled = 1.0: "
            "every bit decoded from the counters summed over all tested patches (docs/method.md, "
            "\"Pooled decoding\").\n\n";
    out_ << "| attackers' w / c / u | strength | n | trials with C_hat = 1.0 | trials with "
            "c_pooled = 1.0 | median C_hat | min C_hat | worst p | decided present | mean C |\n";
    out_ << "|---|---|---|---|---|---|---|---|---|---|\n";
    for (size_t g = 0; g < groups.size(); ++g) {
      for (size_t c = 0; c < counts.size(); ++c) {
        const TrialSummary o = Summarize(outcomes[g][c]);
        out_ << "| " << groups[g].params << " | " << Fmt("%g", groups[g].scale) << " (alpha "
             << Fmt("%.5f", groups[g].other.strength) << ") | " << counts[c] << " | " << o.perfect
             << " of " << o.trials << " | " << o.pooled_perfect << " of " << o.trials << " | "
             << Fmt("%.3f", o.median_c_hat) << " | " << Fmt("%.3f", o.min_c_hat) << " | "
             << PValue(o.worst.p_value, o.worst.log10_p_value) << " | " << o.present << " of "
             << o.trials << " | " << Fmt("%.3f", o.mean_c) << " |\n";
      }
    }
    out_ << "\n";
    ChipsPerBit(p16, m16->record);
    return Status::Ok();
  }

  // The owner's chips per bit, m / w per patch, and what a per-patch decoder
  // could at most recover if n equal-strength marks each add +-alpha l to every
  // one of its coefficients (per-chip signal-to-interference 1/n, Gaussian
  // capacity 0.5 log2(1 + 1/n) bits per chip).
  void ChipsPerBit(const WatermarkParams& p, const EmbedRecord& record) {
    std::vector<double> points, coefficients;
    for (size_t k = 0; k < record.patches.size(); ++k) {
      points.push_back(static_cast<double>(record.patches[k].size()));
      // Marked() keeps every basis in the record; its columns are the m used.
      coefficients.push_back(static_cast<double>(record.bases[k].vectors.cols()));
    }
    const auto [min_a, max_a] = std::minmax_element(points.begin(), points.end());
    const auto [min_m, max_m] = std::minmax_element(coefficients.begin(), coefficients.end());
    out_ << "Owner's " << Label(p) << " mark: " << record.patches.size() << " patches of "
         << Span("%.0f", *min_a, *max_a) << " points, m = " << Span("%.0f", *min_m, *max_m)
         << " coefficients; chips per bit m / w: min " << Fmt("%.2f", *min_m / p.bits)
         << ", median " << Fmt("%.2f", Median(coefficients) / p.bits) << ", max "
         << Fmt("%.2f", *max_m / p.bits) << " (a bit gets floor or ceil of m / w chips: "
         << Span("%.0f", std::floor(*min_m / p.bits), std::ceil(*max_m / p.bits)) << ").";
    out_ << " If each of n further equal-strength marks adds +-alpha l to every coefficient, a "
            "chip's signal-to-interference power is 1/n and one patch can carry at most "
            "m * 0.5 log2(1 + 1/n) bits:";
    for (int n : {1, 5, 10}) {
      const double per_chip = 0.5 * std::log2(1.0 + 1.0 / n);
      out_ << (n == 1 ? " " : ", ") << Span("%.1f", *min_m * per_chip, *max_m * per_chip)
           << " at n = " << n;
    }
    out_ << " (the mark has " << p.bits << " bits).\n\n";
  }

  // Re-embedding against larger owner patches. The paper leaves the patch size
  // to the user and notes that large patches give more redundancy; here the
  // attackers run with all of the owner's parameters, patch size included, at
  // full strength. The model columns assume full overlap: each further mark
  // adds +-alpha l to every one of the owner's coefficients, so a bit with K
  // chips decodes with probability Phi(sqrt(K / n)).
  Status PatchSizeTrials() {
    const int trials = options_.patch_trials;
    const std::vector<int> counts = {5, 10};
    struct Row {
      int factor = 0;
      size_t patches = 0;
      std::string points, chips;
      std::vector<ModelPrediction> model;               // per count
      std::vector<std::vector<TrialOutcome>> outcomes;  // [count][trial]
    };
    std::vector<Row> rows;
    EmbedOptions eo;
    eo.threads = options_.threads;
    eo.copy_nonce = CopyNonce{};  // a fixed copy: the tables repeat run to run
    for (int factor : {1, 4, 8}) {
      WatermarkParams p = ParamSet(16, 3, 20);
      p.patch_size = factor * p.bits * p.chip_rate * p.freq_usage;
      log_ << "embedding " << Label(p) << " with patch size " << p.patch_size << " ...\n";
      PM_ASSIGN_OR_RETURN(EmbedResult owner, Embed(model_, kOwnerKey, p, eo));
      Row row;
      row.factor = factor;
      row.patches = owner.record.patches.size();
      std::vector<double> points, chips;
      std::vector<int> m_per_patch;
      for (size_t k = 0; k < row.patches; ++k) {
        points.push_back(static_cast<double>(owner.record.patches[k].size()));
        m_per_patch.push_back(static_cast<int>(owner.record.bases[k].vectors.cols()));
        chips.push_back(static_cast<double>(m_per_patch.back()) / p.bits);
      }
      row.points = Span("%.0f", points);
      row.chips = Span("%.1f", chips);
      for (int n : counts) row.model.push_back(FullOverlapModel(m_per_patch, p.bits, n));
      row.outcomes.resize(counts.size());
      for (int t = 0; t < trials; ++t) {
        log_ << "patch size x" << factor << ":\n";
        PM_ASSIGN_OR_RETURN(
            std::vector<TrialOutcome> chain,
            ReembedTrial(owner, p, "patch trial " + std::to_string(t) + " ", counts));
        for (size_t c = 0; c < counts.size(); ++c) row.outcomes[c].push_back(chain[c]);
      }
      rows.push_back(std::move(row));
    }

    out_ << "### Re-embedding against larger patches\n\n";
    out_ << "The owner marks with 16/3/20 at patch sizes of 1, 4 and 8 times the minimum "
            "u c w = 960 points; then n further marks are embedded with the owner's parameters, "
            "patch size included, at full strength, with keys \"patch trial t other owner i\". "
         << trials
         << " trials per patch size. Model: full overlap, a bit with K chips decodes with "
            "probability Phi(sqrt(K / n)); model P(C_hat = 1) is the chance that at least one "
            "patch decodes all 16 bits.\n\n";
    out_ << "| patch size | patches | points per patch | chips per bit | n | model mean C | mean C "
            "| model "
            "P(C_hat = 1) | trials with C_hat = 1.0 | worst p | decided present |\n";
    out_ << "|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const Row& row : rows) {
      for (size_t c = 0; c < counts.size(); ++c) {
        const TrialSummary o = Summarize(row.outcomes[c]);
        out_ << "| " << row.factor << " x | " << row.patches << " | " << row.points << " | "
             << row.chips << " | " << counts[c] << " | " << Fmt("%.3f", row.model[c].mean_c)
             << " | " << Fmt("%.3f", o.mean_c) << " | " << Fmt("%.2f", row.model[c].p_perfect)
             << " | " << o.perfect << " of " << o.trials << " | "
             << PValue(o.worst.p_value, o.worst.log10_p_value) << " | " << o.present << " of "
             << o.trials << " |\n";
      }
    }
    out_ << "\n";
    return Status::Ok();
  }

  // Walks `levels` from weak to strong; reports the last level decided present.
  Status Sweep(const std::string& family, const WatermarkParams& p,
               const std::vector<double>& levels,
               const std::function<Result<PointCloud>(const PointCloud&, double)>& attack,
               const std::function<std::string(double)>& show) {
    PM_ASSIGN_OR_RETURN(const EmbedResult* m, Marked(p));
    std::string strongest = "none", first_fail = "-", at_strongest = "-";
    for (double level : levels) {
      PM_ASSIGN_OR_RETURN(PointCloud attacked, attack(m->marked, level));
      PM_ASSIGN_OR_RETURN(VerifyReport r, Check(*m, attacked));
      log_ << family << " " << show(level) << ": " << (r.present ? "present" : "absent") << " p "
           << r.p_value << " C_hat " << r.c_hat << "\n";
      if (!r.present) {
        first_fail = show(level) + " (p " + PValue(r) + ", C_hat " + Fmt("%.2f", r.c_hat) + ")";
        break;
      }
      strongest = show(level);
      at_strongest = "p " + PValue(r) + ", C_hat " + Fmt("%.2f", r.c_hat);
    }
    out_ << "| " << family << " | " << Label(p) << " | " << strongest << " | " << at_strongest
         << " | " << first_fail << " |\n";
    return Status::Ok();
  }

  Status Sweeps() {
    out_ << "### Beyond the paper: the strongest level still decided present\n\n";
    out_ << "Each family is attacked at increasing levels until the decision turns absent (or the "
            "ladder ends).\n\n";
    out_ << "| attack family | w / c / u | strongest level present | result there | first level "
            "absent |\n";
    out_ << "|---|---|---|---|---|\n";
    const uint64_t seed = options_.seed;
    const WatermarkParams p56 = ParamSet(56, 3, 10), p16n = ParamSet(16, 3, 60);
    auto noise = [seed](const PointCloud& c, double level) {
      NoiseOptions o;
      o.intensity = level;
      o.seed = seed;
      return AddUniformNoise(c, o);
    };
    const std::vector<double> noise_levels = {0.001, 0.002, 0.003, 0.004, 0.006,
                                              0.008, 0.012, 0.016, 0.024, 0.032};
    auto show_noise = [](double v) { return "intensity " + Fmt("%g", v); };
    PM_RETURN_IF_ERROR(Sweep("uniform noise", p16n, noise_levels, noise, show_noise));
    PM_RETURN_IF_ERROR(Sweep("uniform noise", p56, noise_levels, noise, show_noise));
    auto show_percent = [](double v) { return Fmt("%g", v) + " %"; };
    PM_RETURN_IF_ERROR(Sweep(
        "random removal", p56, {50, 75, 90, 95, 97.5, 99},
        [seed](const PointCloud& c, double level) {
          RemovalOptions o;
          o.percent = level;
          o.seed = seed;
          return RemoveRandomPoints(c, o);
        },
        show_percent));
    PM_RETURN_IF_ERROR(Sweep(
        "cropping (half-space, +x)", p56, {50, 75, 85, 90, 95, 97.5},
        [](const PointCloud& c, double level) {
          HalfSpaceCropOptions o;
          o.percent = level;
          return CropHalfSpace(c, o);
        },
        show_percent));
    auto show_iter = [](double v) { return Fmt("%g", v) + " iterations"; };
    PM_RETURN_IF_ERROR(Sweep(
        "Laplacian smoothing, lambda 0.5", p56, {1, 2, 5, 10, 20, 50, 100},
        [](const PointCloud& c, double level) {
          LaplacianSmoothingOptions o;
          o.iterations = static_cast<int>(level);
          return SmoothLaplacian(c, o);
        },
        show_iter));
    PM_RETURN_IF_ERROR(Sweep(
        "Taubin smoothing, lambda 0.5 mu -0.53", p56, {5, 10, 20, 50, 100, 200},
        [](const PointCloud& c, double level) {
          TaubinSmoothingOptions o;
          o.iterations = static_cast<int>(level);
          return SmoothTaubin(c, o);
        },
        show_iter));
    PM_RETURN_IF_ERROR(Sweep(
        "coordinate quantization", p56, {12, 10, 9, 8, 7, 6, 5, 4},
        [](const PointCloud& c, double level) {
          QuantizationOptions o;
          o.bits = static_cast<int>(level);
          return QuantizeCoordinates(c, o);
        },
        [](double v) { return Fmt("%g", v) + " bits"; }));
    out_ << "\n";
    return Status::Ok();
  }

  Status Colors() {
    PM_ASSIGN_OR_RETURN(CloudFile file, ReadCloudFile(options_.color_model));
    const PointCloud& cloud = file.cloud();
    if (!cloud.has_colors()) return InvalidArgument(options_.color_model + " has no colors");
    out_ << "### Colors: "
         << options_.color_model.substr(options_.color_model.find_last_of('/') + 1) << "\n\n";
    WatermarkParams p = ParamSet(56, 3, 10);
    p.colors = true;
    p.strength = 0;  // the colors alone carry the mark here
    p.color_strength = 0.01;
    log_ << "embedding colors ...\n";
    EmbedOptions eo;
    eo.threads = options_.threads;
    eo.copy_nonce = CopyNonce{};  // a fixed copy: the tables repeat run to run
    PM_ASSIGN_OR_RETURN(EmbedResult m, Embed(cloud, kOwnerKey, p, eo));
    // The file stores uchar channels: verify what a reader of the file gets.
    PointCloud stored = m.marked;
    stored.colors = stored.colors.array().round().cwiseMax(0).cwiseMin(255);
    const double color_rms =
        std::sqrt((stored.colors - cloud.colors).squaredNorm() / (3.0 * cloud.size()));
    const double color_max = (stored.colors - cloud.colors).cwiseAbs().maxCoeff();
    out_ << cloud.size() << " points, " << m.record.patches.size()
         << " patches, 56/3/10, geometry untouched "
         << "(strength 0), color strength 0.01 of the 0..255 range. After rounding to uchar: RMS "
            "color change "
         << Fmt("%.3f", color_rms) << " levels per channel, max " << Fmt("%.0f", color_max)
         << " levels.\n\n";
    out_ << "| attack | C_hat | p-value | decision | patches |\n|---|---|---|---|---|\n";
    VerifyOptions vo;
    vo.threads = options_.threads;
    vo.reference_resampling = !options_.paper_resampling;
    PM_ASSIGN_OR_RETURN(VerifyReport none, Verify(cloud, m.record, kOwnerKey, stored, vo));
    out_ << "| none | " << Fmt("%.3f", none.c_hat) << " | " << PValue(none) << " | "
         << (none.present ? "present" : "absent") << " | " << none.patches_tested << "/"
         << none.patches.size() << " |\n";
    RemovalOptions ro;
    ro.percent = 50;
    ro.seed = options_.seed;
    PM_ASSIGN_OR_RETURN(PointCloud removed, RemoveRandomPoints(stored, ro));
    PM_ASSIGN_OR_RETURN(VerifyReport half, Verify(cloud, m.record, kOwnerKey, removed, vo));
    out_ << "| 50 % point removal | " << Fmt("%.3f", half.c_hat) << " | " << PValue(half) << " | "
         << (half.present ? "present" : "absent") << " | " << half.patches_tested << "/"
         << half.patches.size() << " |\n";
    PM_ASSIGN_OR_RETURN(VerifyReport wrong, Verify(cloud, m.record, "wrong key", stored, vo));
    out_ << "| none, wrong key | " << Fmt("%.3f", wrong.c_hat) << " | " << PValue(wrong) << " | "
         << (wrong.present ? "present" : "absent") << " | " << wrong.patches_tested << "/"
         << wrong.patches.size() << " |\n\n";
    return Status::Ok();
  }

  const RobustnessBenchOptions& options_;
  std::ostream& out_;
  std::ostream& log_;
  PointCloud model_;
  std::map<std::string, EmbedResult> marked_;
  std::map<std::string, double> embed_seconds_;
};

}  // namespace

Status RunRobustnessBench(const RobustnessBenchOptions& options, std::ostream& out,
                          std::ostream& log) {
  if (options.wrong_keys < 1) return InvalidArgument("wrong-key trials must be >= 1");
  if (options.reembed_trials < 0) {
    return InvalidArgument("re-embedding trials must be >= 0 (0 skips them), got " +
                           std::to_string(options.reembed_trials));
  }
  return Bench(options, out, log).Run();
}

}  // namespace pointmark::lab
