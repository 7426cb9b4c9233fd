// The watermarking method end to end: Embed (docs/method.md "Embedding" 1-11)
// and Verify (docs/method.md "Extraction" 1-5, plus a calibrated p-value).
//
// Thread safety: Embed and Verify are reentrant; they run patches in parallel
// on up to `threads` threads of their own and share no mutable state.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/extract/registration.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark_bits.h"

namespace pointmark {

// Limits of WatermarkParams::Validate beyond the paper's ranges: they keep
// u*c*w inside an int and one patch's basis (a x floor(a/u) floats, a < 2S)
// within 256 MiB, whatever a request or a record holds.
inline constexpr int kMaxChipRate = 100;
inline constexpr int kMaxFreqUsage = 100;
inline constexpr int64_t kMaxBasisBytes = int64_t{256} << 20;

struct WatermarkParams {
  int bits = 56;        // w: watermark bits, 1..160.
  int chip_rate = 3;    // c: each bit spread over c coefficients, 1..100.
  int freq_usage = 10;  // u: a patch of a points uses m = floor(a/u) eigenvectors; 1..100.
  // alpha: modulation as a fraction of the bounding-box diagonal l
  // (Z' = Z +- p_j * alpha * l). RMS displacement is alpha * sqrt(3/u) * l.
  // Default 0.0018: RMS 0.099 % of the diagonal at u = 10.
  double strength = 0.0018;
  // Target patch size S; patches hold [S, 2S) points. 0 means u*c*w (the
  // paper's minimum a_min). Must be >= u*c*w, and small enough that a basis of
  // (2S)^2/u floats fits kMaxBasisBytes (S <= 12,955 at u = 10, 4,096 at u = 1).
  int patch_size = 0;
  int neighbors = 8;  // k of the kNN graph, 6..12 as the paper.
  PrngMode prng = PrngMode::kKeyed;
  bool colors = false;  // also modulate RGB colors over the same graph.
  // Color strength as a fraction of the color range (255 for uchar).
  // Default 0.004 (about 1 level of 255 per coefficient).
  double color_strength = 0.004;
  // [ours] Skip the null-space eigenvectors (one per connected component of
  // the patch graph) and use the next m: they absorb registration error.
  bool skip_null_space = true;

  int min_patch_points() const { return bits * chip_rate * freq_usage; }
  // Whether copies embedded with these and `other` get the same patches and
  // bases: those depend on w, c, u, S (0 resolved), k and the null-space
  // rule, not on the strength, the PRNG or colors.
  bool SamePatchingAs(const WatermarkParams& other) const;
  // Checks ranges; messages state the rule with the numbers.
  Status Validate() const;
};

// The secret key K: any non-empty byte string (the server uses 32 random bytes).
using SecretKey = std::string;

// One patch's spectral basis: the m eigenvectors used for embedding.
struct PatchBasis {
  Eigen::VectorXd eigenvalues;  // m, increasing
  Eigen::MatrixXf vectors;      // a x m, orthonormal columns (float32 suffices)
  int null_dimension = 0;       // eigenvectors skipped below the basis
};

// Everything extraction needs besides the key and the original cloud.
struct EmbedRecord {
  WatermarkParams params;
  // H = SHA-1(K ++ f_e ++ f_v). Secret (it determines bits and signs): kept
  // in memory only; serialized records omit it and Verify recomputes it from
  // the key and `frame`.
  std::array<uint8_t, 20> watermark_hash{};
  PcaFrame frame;       // of the original, as hashed
  double diagonal = 0;  // l, of the original
  int64_t point_count = 0;
  std::array<uint8_t, 32> original_digest{};  // SHA-256 of the original positions
  std::array<uint8_t, 32> marked_digest{};    // SHA-256 of the marked positions
  std::vector<std::vector<int32_t>> patches;  // point indices per patch
  std::vector<PatchBasis> bases;              // one per patch (may be empty: see Verify)
  // This copy's nonce (watermark_bits.h): H is derived from K and it. None in
  // records of format version 1, made before copies had their own marks:
  // they keep the paper's H = SHA-1(K ++ f_e ++ f_v).
  std::optional<CopyNonce> copy_nonce;
};

struct Distortion {
  double rms = 0;           // RMS point displacement, in coordinate units
  double max = 0;           // largest point displacement
  double rms_fraction = 0;  // rms / diagonal
  double max_fraction = 0;  // max / diagonal
  double color_rms = 0;     // RMS color change per channel (colors only)
};

// Receives each patch's basis as soon as it is computed (from any worker
// thread, one call per patch, patches in any order). When set, Embed passes
// the bases here instead of keeping them in EmbedResult::record.bases, so
// memory holds one basis per worker, not all of them.
using BasisSink = std::function<Status(size_t patch, PatchBasis basis)>;
// Supplies a stored basis for Verify (called from worker threads).
using BasisSource = std::function<Result<PatchBasis>(size_t patch)>;

// Receives the record once its patch layout is known (see EmbedOptions).
using LayoutSink = std::function<Status(const EmbedRecord& record)>;

struct EmbedOptions {
  int threads = 0;       // 0 = hardware concurrency
  BasisSink basis_sink;  // default: keep bases in the record
  // Called once, after patching and before any basis reaches basis_sink, with
  // the record so far: parameters, frame, diagonal, original digest and
  // patches (not yet marked_digest or bases). Lets a basis sink write each
  // basis at its final place in a record file (RecordFileWriter). Default: none.
  LayoutSink layout_sink;
  // The copy's nonce. Default (none): a fresh random one, so that every call
  // makes a copy of its own; set it to reproduce a copy exactly.
  std::optional<CopyNonce> copy_nonce;
  // Mark with the paper's H, no nonce: every call on one cloud and key then
  // makes the same copy (the paper's behaviour, for its tables). Default false.
  bool paper_hash = false;
  // The patch layout to use instead of computing it (not owned; must outlive
  // the call): a further copy repeats its source's layout, which the
  // patching of an earlier build made. It must cover the cloud as a record's
  // layout does (CheckRecord's rules). Default: none, BuildPatches.
  const std::vector<std::vector<int32_t>>* layout = nullptr;
  // Supplies patch k's basis instead of solving it: a further copy of one
  // source reuses the first copy's eigenvectors (they depend on the original
  // and the patching parameters only). Each is checked against its patch's
  // shape. Default: solve every patch.
  BasisSource basis_source;
};

struct EmbedResult {
  PointCloud marked;
  EmbedRecord record;
  Distortion distortion;
};

// Embeds the watermark derived from `key` into `original`.
// Fails with kInvalidArgument when the cloud is too small ("cloud has 900
// points, parameters need at least u*c*w = 1680") or parameters are invalid,
// kInternal when an eigen solve does not converge, kCancelled when progress
// asks to stop.
Result<EmbedResult> Embed(const PointCloud& original, const SecretKey& key,
                          const WatermarkParams& params, const EmbedOptions& options = {},
                          const Progress& progress = {});

// SHA-256 of `positions` as stored (column-major doubles: the x column, then
// y, then z; little-endian hosts): the digests EmbedRecord keeps.
Sha256Digest PositionsDigest(const Eigen::MatrixX3d& positions);

// kInvalidArgument unless `original` is the cloud `record` was made from (point
// count and positions digest) and the record is self-consistent (valid
// parameters, patch indices in range, one basis per patch or none).
Status CheckRecord(const PointCloud& original, const EmbedRecord& record);

// An original and the record made from it that passed CheckRecord, so that
// work done per patch need not hash the whole cloud again. Holds pointers:
// both must outlive it and stay unchanged. Copyable; thread-safe to read.
class CheckedRecord {
 public:
  // CheckRecord's errors.
  static Result<CheckedRecord> Create(const PointCloud* original, const EmbedRecord* record);
  const PointCloud& original() const { return *original_; }
  const EmbedRecord& record() const { return *record_; }

 private:
  CheckedRecord(const PointCloud* original, const EmbedRecord* record)
      : original_(original), record_(record) {}
  const PointCloud* original_;
  const EmbedRecord* record_;
};

// Recomputes one patch's basis from the original (for a lost eigenvector
// cache). The caller compares eigenvalues with the stored ones.
// kInvalidArgument for a patch outside the record.
Result<PatchBasis> ComputePatchBasis(const CheckedRecord& checked, size_t patch);
// The same after CheckRecord (one hash of the cloud per call).
Result<PatchBasis> ComputePatchBasis(const PointCloud& original, const EmbedRecord& record,
                                     size_t patch);

struct VerifyOptions {
  RegistrationMode registration = RegistrationMode::kAuto;
  std::vector<Correspondence> correspondences;  // >= 4 for kAffine
  // Decide "present" when the corrected p-value is at most this. Default 1e-6.
  double p_threshold = 1e-6;
  // The paper's rule, reported alongside: C_hat > paper_threshold.
  double paper_threshold = 0.75;
  int threads = 0;  // 0 = hardware concurrency
  // Where bases come from when record.bases is empty. Default: recompute
  // from the original (ComputePatchBasis), which is slow.
  BasisSource basis_source;
  // The original's global-registration descriptors (ComputeOriginalFeatures
  // with default options, kept with the escrow) and, when derived, its own
  // MLS reference (AddOwnSurfaceReference); not owned, may be null (then
  // each is computed when needed).
  const OriginalFeatures* original_features = nullptr;
  // Wall-time budget of the global registration (GlobalRegistrationOptions::
  // time_budget_seconds). Default 1.5; tests raise it so that their results
  // do not depend on the machine's speed (sanitizer builds are slow).
  double registration_budget_seconds = 1.5;
  // Register by this pose alone (RegistrationOptions::pose_hint), e.g. the
  // one identify's ranking fitted. Default: none (the hypothesis search).
  std::optional<AffineTransform> registration_hint;
  // [ours] Extraction step 2 measures each displacement against the
  // original's own MLS surface (the original projected onto itself with the
  // same rules) instead of against the original point. The paper's form also
  // measures the original's roughness (scanner noise, quantization), which
  // on a noisy scan can drown a mark of 0.1 % of the diagonal. Default true;
  // false is the paper's form.
  bool reference_resampling = true;
};

struct PatchReport {
  int points = 0;
  double coverage = 0;     // share of the patch's points with suspect surface nearby
  bool missing = false;    // no point covered: not evidence either way
  double correlation = 0;  // C = matched bits / w (ties count as erasures)
  int erasures = 0;        // bits whose counter S_i was exactly 0
  double z_score = 0;      // matched-filter statistic, N(0,1) under the null
  double p_value = 1;      // one-sided, uncorrected
};

struct VerifyReport {
  bool present = false;             // p_value <= p_threshold
  bool paper_rule_present = false;  // c_hat > paper_threshold
  double c_hat = 0;                 // max over covered patches of C
  // [ours] C of the bits decoded from the counters S_i summed over every
  // tested patch (each patch's counters scaled by 1/|s|): the bits are the
  // same in all patches, so pooling gathers every chip of the suspect.
  double c_pooled = 0;
  double p_value = 1;        // false-alarm probability, corrected for patches tested
  double log10_p_value = 0;  // finite even when p_value underflows to 0
  double p_value_bound = 1;  // distribution-free (Hoeffding) upper bound on it
  double combined_z = 0;     // Stouffer combination over covered patches
  int patches_tested = 0;
  std::string registration;  // "pca+icp", "affine+icp", "none", ...
  Eigen::Matrix3d registration_linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d registration_translation = Eigen::Vector3d::Zero();
  double registration_rms = 0;  // RMS residual after registration, coordinate units
  // Share of the suspect within 1.5 original spacings of the original after
  // registration, in [0, 1] (RegistrationResult::overlap).
  double registration_overlap = 0;
  // Global registration hit its time budget (the pose may depend on speed).
  bool registration_budget_exhausted = false;
  // Why registration or the test had little to go on, e.g. "suspect has 3
  // points, registration needs at least 4"; empty otherwise.
  std::string registration_note;
  std::vector<PatchReport> patches;
  bool colors_checked = false;
};

// What extraction measured on a suspect before any key is applied: the
// registration and per patch its coverage and chip values s_j (extraction
// steps 1-3). Every copy of one source (same original and patches) can be
// tested on it (Detect), so that tracing N copies registers and projects once.
struct SuspectSpectra {
  VerifyReport measured;  // registration fields, patches' points, coverage, missing
  std::vector<std::vector<double>> chips;  // per patch: s_j; empty when missing
};

// Steps 1-3 of Verify. Same inputs, errors and basis sources as Verify.
Result<SuspectSpectra> ExtractSpectra(const PointCloud& original, const EmbedRecord& record,
                                      const PointCloud& suspect, const VerifyOptions& options = {},
                                      const Progress& progress = {});

// Steps 4-5 for one copy: its key's bits and signs (H from `key`, `frame`
// and `nonce`; w and the PRNG from `params`) against the measured chips.
// Patches hold as many chips as the copy's params give them.
VerifyReport Detect(const SuspectSpectra& spectra, const WatermarkParams& params,
                    const PcaFrame& frame, const SecretKey& key,
                    const std::optional<CopyNonce>& nonce, const VerifyOptions& options = {});

// Derives features->own_surface_offsets from `original`, the cloud the
// features describe, so that Verify does not project the original onto
// itself on every call (about a third of its work on the bunny). Threads as
// VerifyOptions::threads. Errors as ProjectOntoSurface.
Status AddOwnSurfaceReference(const Eigen::MatrixX3d& original, int threads,
                              OriginalFeatures* features);

// What the escrow keeps for Verify beside the record: the registration
// descriptors (ComputeOriginalFeatures, default options) with the
// own-surface reference added. Errors as those two.
Result<OriginalFeatures> ComputeEscrowedFeatures(const Eigen::MatrixX3d& original, int threads);

// Tests `suspect` for the watermark of (`original`, `record`, `key`).
// Bases come from `record.bases` when it holds one per patch, else from
// `options.basis_source`, else they are recomputed from the original. Fails with kInvalidArgument
// when the original does not match the record's digest.
Result<VerifyReport> Verify(const PointCloud& original, const EmbedRecord& record,
                            const SecretKey& key, const PointCloud& suspect,
                            const VerifyOptions& options = {}, const Progress& progress = {});

}  // namespace pointmark
