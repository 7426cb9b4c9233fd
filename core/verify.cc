// Verify (docs/method.md "Extraction" 1-5 and the calibrated decision).
#include <algorithm>
#include <cmath>
#include <future>
#include <mutex>
#include <string>

#include "base/parallel.h"
#include "core/extract/detection.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/mls.h"
#include "core/geometry/point_spacing.h"
#include "core/modulation.h"
#include "core/patch_basis.h"
#include "core/watermark.h"

namespace pointmark {

namespace {

Status CheckVerifyInputs(const PointCloud& suspect, const VerifyOptions& options) {
  if (suspect.size() == 0) return InvalidArgument("suspect cloud is empty");
  if (!suspect.positions.allFinite()) return InvalidArgument("suspect has non-finite coordinates");
  if (!(options.p_threshold > 0 && options.p_threshold < 1)) {
    return InvalidArgument("p-value threshold must be in (0, 1), got " +
                           FormatNumber(options.p_threshold));
  }
  return Status::Ok();
}

// The signals extraction step 3 projects: per original point the summed
// coordinate (or color) difference of the suspect's surface; points the
// suspect does not cover count as unchanged.
struct DisplacementSignals {
  Eigen::VectorXd geometry;
  Eigen::VectorXd color;  // empty unless colors are checked
};

// `reference` holds, per original point, what the suspect's projection is
// compared with: the original point itself or its projection on the
// original's own MLS surface (VerifyOptions::reference_resampling).
DisplacementSignals Displacements(const PointCloud& original, const PointCloud& suspect,
                                  const MlsProjection& projection,
                                  const Eigen::MatrixX3d& reference, const KdTree& tree,
                                  bool colors) {
  const int64_t n = original.size();
  DisplacementSignals out;
  out.geometry.resize(n);
  for (int64_t i = 0; i < n; ++i) {
    out.geometry(i) =
        projection.covered[i] ? (projection.points.row(i) - reference.row(i)).sum() : 0.0;
  }
  if (colors) {
    const Eigen::MatrixX3d interpolated =
        InterpolateAttributes(projection.points, tree, suspect.colors, 4);
    out.color.resize(n);
    for (int64_t i = 0; i < n; ++i) {
      out.color(i) =
          projection.covered[i] ? (interpolated.row(i) - original.colors.row(i)).sum() : 0.0;
    }
  }
  return out;
}

// The original's own MLS surface at its points (VerifyOptions::
// reference_resampling), as offsets from them rounded to float: the form the
// escrow keeps, so a reference computed here and an escrowed one are equal.
Result<Eigen::MatrixX3f> OwnSurfaceOffsets(const Eigen::MatrixX3d& original, int threads) {
  PM_ASSIGN_OR_RETURN(Eigen::MatrixX3d projected, ProjectOntoOwnSurface(original, threads));
  return Eigen::MatrixX3f((projected - original).cast<float>());
}

}  // namespace

Result<SuspectSpectra> ExtractSpectra(const PointCloud& original, const EmbedRecord& record,
                                      const PointCloud& suspect, const VerifyOptions& options,
                                      const Progress& progress) {
  PM_RETURN_IF_ERROR(CheckRecord(original, record));
  PM_RETURN_IF_ERROR(CheckVerifyInputs(suspect, options));
  const WatermarkParams& params = record.params;
  SuspectSpectra spectra;
  VerifyReport& report = spectra.measured;
  report.patches.resize(record.patches.size());
  spectra.chips.resize(record.patches.size());
  for (size_t k = 0; k < record.patches.size(); ++k) {
    report.patches[k].points = static_cast<int>(record.patches[k].size());
  }

  progress.Report("registration", 0);
  RegistrationOptions reg_options;
  reg_options.mode = options.registration;
  reg_options.original_features = options.original_features;
  reg_options.global.time_budget_seconds = options.registration_budget_seconds;
  reg_options.pose_hint = options.registration_hint;
  // A copy in place shows the mark's own displacement: RMS alpha sqrt(3/u) l
  // (docs/method.md embedding step 8).
  reg_options.identity_accept_distance =
      1.5 * params.strength * std::sqrt(3.0 / params.freq_usage) * record.diagonal;
  // Too little suspect to register is a result (absent, with the reason),
  // not an error: suspects come from the wild.
  const auto nothing_to_test = [&](std::string note) {
    report.registration = RegistrationModeName(options.registration);
    report.registration_note = std::move(note);
    for (PatchReport& pr : report.patches) pr.missing = true;
    return spectra;
  };
  const int64_t needed = options.registration == RegistrationMode::kNone ? 1 : 4;
  if (suspect.size() < needed) {
    return nothing_to_test("suspect has " + std::to_string(suspect.size()) +
                           " points, registration needs at least " + std::to_string(needed));
  }
  // The reference needs only the original: escrowed with its features, or
  // computed beside registration.
  const Eigen::MatrixX3f* escrowed_offsets =
      options.original_features != nullptr &&
              options.original_features->own_surface_offsets.rows() == original.size()
          ? &options.original_features->own_surface_offsets
          : nullptr;
  std::future<Result<Eigen::MatrixX3f>> reference;
  if (options.reference_resampling && escrowed_offsets == nullptr) {
    // One thread asked for: computed where it is needed, after registration.
    const auto policy = options.threads == 1 ? std::launch::deferred : std::launch::async;
    reference = std::async(policy, [&original, threads = options.threads] {
      return OwnSurfaceOffsets(original.positions, threads);
    });
  }
  Result<RegistrationResult> registered = Register(original.positions, suspect.positions,
                                                   options.correspondences, reg_options, progress);
  if (registered.status().code() == StatusCode::kFailedPrecondition) {
    return nothing_to_test(registered.status().message());
  }
  PM_RETURN_IF_ERROR(registered.status());
  const RegistrationResult& reg = *registered;
  report.registration = reg.method;
  report.registration_linear = reg.suspect_to_original.linear;
  report.registration_translation = reg.suspect_to_original.translation;
  report.registration_rms = reg.rms;
  report.registration_overlap = reg.overlap;
  report.registration_budget_exhausted = reg.budget_exhausted;
  report.registration_note = reg.note;
  progress.Report("registration", 1);

  progress.Report("mls", 0);
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(reg.suspect_to_original.Apply(suspect.positions)));
  MlsOptions mls_options;
  mls_options.threads = options.threads;
  // Registration measured the original's spacing on the same points.
  mls_options.query_spacing = reg.original_spacing;
  PM_ASSIGN_OR_RETURN(MlsProjection projection,
                      ProjectOntoSurface(original.positions, tree, mls_options, progress));
  Eigen::MatrixX3d reference_points;
  if (options.reference_resampling) {
    if (escrowed_offsets != nullptr) {
      reference_points = original.positions + escrowed_offsets->cast<double>();
    } else {
      PM_ASSIGN_OR_RETURN(Eigen::MatrixX3f offsets, reference.get());
      reference_points = original.positions + offsets.cast<double>();
    }
  }
  progress.Report("mls", 1);

  report.colors_checked = params.colors && original.has_colors() && suspect.has_colors();
  const DisplacementSignals signals =
      Displacements(original, suspect, projection,
                    options.reference_resampling ? reference_points : original.positions, tree,
                    report.colors_checked);

  std::mutex progress_mu;
  size_t done = 0;
  Status status = ParallelFor(
      record.patches.size(), options.threads,
      [&](size_t k) -> Status {
        const auto& idx = record.patches[k];
        PatchReport& pr = report.patches[k];
        int covered = 0;
        for (int32_t i : idx) covered += projection.covered[i];
        pr.coverage = static_cast<double>(covered) / static_cast<double>(idx.size());
        pr.missing = covered == 0;
        if (pr.missing) return Status::Ok();

        PatchBasis computed;
        const PatchBasis* basis = nullptr;
        if (!record.bases.empty()) {
          basis = &record.bases[k];
        } else if (options.basis_source) {
          PM_ASSIGN_OR_RETURN(computed, options.basis_source(k));
          basis = &computed;
        } else {
          PM_ASSIGN_OR_RETURN(computed, BasisOfPatch(Gather(original.positions, idx), params));
          basis = &computed;
        }
        PM_RETURN_IF_ERROR(CheckBasisShape(*basis, k, idx.size(), params));
        const Eigen::MatrixXf& v = basis->vectors;
        auto project = [&](const Eigen::VectorXd& signal) {
          Eigen::VectorXd local(static_cast<Eigen::Index>(idx.size()));
          for (size_t i = 0; i < idx.size(); ++i)
            local(static_cast<Eigen::Index>(i)) = signal(idx[i]);
          return ProjectOnBasis(v, local);  // s_j = Z~_j - Z_j, summed over channels
        };
        Eigen::VectorXd s = project(signals.geometry);
        if (report.colors_checked) {
          // Geometry and color chips, each normalised, add into one matched filter.
          const Eigen::VectorXd sc = project(signals.color);
          const double ng = s.norm(), nc = sc.norm();
          s = (ng > 0 ? s / ng : s) + (nc > 0 ? sc / nc : sc);
        }
        spectra.chips[k].assign(s.data(), s.data() + s.size());
        std::lock_guard<std::mutex> lock(progress_mu);
        progress.Report("detect",
                        static_cast<double>(++done) / static_cast<double>(record.patches.size()));
        return Status::Ok();
      },
      progress);
  PM_RETURN_IF_ERROR(status);
  return spectra;
}

VerifyReport Detect(const SuspectSpectra& spectra, const WatermarkParams& params,
                    const PcaFrame& frame, const SecretKey& key,
                    const std::optional<CopyNonce>& nonce, const VerifyOptions& options) {
  const Sha1Digest hash = WatermarkHash(key, frame, nonce);
  const std::vector<uint8_t> bits = WatermarkBits(hash, params.bits);
  VerifyReport report = spectra.measured;
  std::vector<double> scores;
  std::vector<double> pooled(bits.size(), 0.0);
  for (size_t k = 0; k < report.patches.size(); ++k) {
    PatchReport& pr = report.patches[k];
    const std::vector<double>& s = spectra.chips[k];
    if (pr.missing || s.empty()) continue;
    const std::vector<int8_t> signs = ChipSigns(hash, params.prng, k, static_cast<int>(s.size()));
    const PatchStatistics st = ComputePatchStatistics(s, signs, bits);
    pr.correlation = st.correlation;
    pr.erasures = st.erasures;
    pr.z_score = st.z;
    pr.p_value = NormalUpperTail(st.z);
    scores.push_back(pr.z_score);
    report.c_hat = std::max(report.c_hat, pr.correlation);
    for (size_t i = 0; i < bits.size(); ++i) pooled[i] += st.scaled_counters[i];
  }
  report.patches_tested = static_cast<int>(scores.size());
  report.c_pooled = scores.empty() ? 0.0 : MatchedShare(pooled, bits);
  const CombinedDecision decision = CombinePatchScores(scores);
  report.p_value = decision.p_value;
  report.log10_p_value = decision.log10_p_value;
  report.p_value_bound = decision.p_value_bound;
  report.combined_z = decision.combined_z;
  report.present = report.p_value <= options.p_threshold;
  report.paper_rule_present = report.c_hat > options.paper_threshold;
  return report;
}

Result<VerifyReport> Verify(const PointCloud& original, const EmbedRecord& record,
                            const SecretKey& key, const PointCloud& suspect,
                            const VerifyOptions& options, const Progress& progress) {
  if (key.empty()) return InvalidArgument("secret key is empty");
  PM_ASSIGN_OR_RETURN(SuspectSpectra spectra,
                      ExtractSpectra(original, record, suspect, options, progress));
  return Detect(spectra, record.params, record.frame, key, record.copy_nonce, options);
}

Status AddOwnSurfaceReference(const Eigen::MatrixX3d& original, int threads,
                              OriginalFeatures* features) {
  PM_ASSIGN_OR_RETURN(features->own_surface_offsets, OwnSurfaceOffsets(original, threads));
  return Status::Ok();
}

Result<OriginalFeatures> ComputeEscrowedFeatures(const Eigen::MatrixX3d& original, int threads) {
  GlobalRegistrationOptions options;
  options.threads = threads;  // the descriptors do not depend on it
  PM_ASSIGN_OR_RETURN(OriginalFeatures features, ComputeOriginalFeatures(original, options));
  PM_RETURN_IF_ERROR(AddOwnSurfaceReference(original, threads, &features));
  return features;
}

}  // namespace pointmark
