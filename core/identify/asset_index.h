// "Identify the source": ranks the escrowed assets a suspect cloud found in
// the wild (any rotation, uniform scale 0.5-2, translation; cropped,
// cluttered, a single view, noisy or thinned) most likely comes from, so that
// the best few can be verified (the watermark test is done elsewhere; this
// only ranks).
//
// Method (descriptor voting for a shortlist, then geometric verification, as
// in image retrieval; here on FPFH):
//  1. Every asset contributes its signature (asset_signature.h): at most
//     `max_descriptors` FPFH descriptors at its scale level. The descriptors
//     of all assets are pooled and searched approximately by a randomized
//     kd-forest (`search_checks` rows examined per query), compared by the
//     Hellinger distance (MapToHellinger, core/extract/fpfh.h).
//  2. The suspect is described at each level the index holds (and
//     `level_offsets` levels either side, for suspects whose density changed:
//     thinned, resampled, cluttered), at voxel = its median spacing *
//     LevelRatio(level), at most `max_query_descriptors` per level.
//  3. Shortlist: each suspect descriptor finds its `neighbors` nearest
//     distinct assets in the pool; each of those whose level is within
//     `level_offsets` of the descriptor's gains 1 - d^2 / d_last^2 (d_last:
//     the farthest of the neighbours, the background of unrelated assets).
//     A generic shape (plane, edge) is about as near to every asset and
//     gains little. With hundreds of assets the true one is rarely the
//     single nearest (5-20 % of the descriptors measured), but often among
//     the nearest few; the `verify_candidates` best assets go on.
//  4. Verification: each shortlisted asset's own descriptors are matched to
//     the suspect's exactly (nearest neighbours, both ways), and RANSAC fits
//     a similarity (scale in [min_scale, max_scale]) to the mutual matches;
//     candidates are ranked by the number of mutual matches it explains
//     (`inliers`), then by the shortlist score. False matches scatter and
//     rarely agree on one pose.
//
// Cost (2 cores, RelWithDebInfo; numbers in bench/identify_bench.cc's
// output): the suspect's descriptors at a few levels, a few thousand
// approximate searches and `verify_candidates` exact matchings of <= 400 x
// 1000 descriptors; memory about 210 KB per asset with the default 1000
// descriptors.
//
// Determinism: Rank's result is a function of the index's content, its
// history of Add and Remove calls (they decide which rows the kd-forests
// were built over, and the search is approximate) and the suspect; not of
// the thread count or timing, unless the time budget cuts it short
// (reported in RankStats::budget_exhausted).
//
// Thread safety: Rank is const and may run concurrently from many threads.
// Add and Remove modify the index: the caller must keep them exclusive with
// each other and with Rank (a reader-writer lock around the index).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/affine_transform.h"
#include "core/identify/asset_signature.h"

namespace pointmark {

struct AssetIndexOptions {
  // The options the assets' signatures were computed with: Add rejects
  // signatures with other normal_neighbors or feature_radius_voxels, and Rank
  // describes suspects with these (min_points applies to the suspect too).
  SignatureOptions signature;
  // Suspect levels tried for an asset at level k: k - level_offsets .. k +
  // level_offsets (one level is a factor sqrt(2) in point spacing: 50 %
  // thinning moves a suspect by one). Default 1.
  int level_offsets = 1;
  // Suspect descriptors per level (farthest-point subset). Default 400.
  int max_query_descriptors = 400;
  // A suspect level is skipped when it has more than this many times the
  // largest downsampled point count of the assets it is compared with (a
  // crop with at most 2x clutter cannot have more). Default 6.
  double max_voxel_excess = 6;
  // Nearest distinct assets found per suspect descriptor (2-16). Default 8.
  int neighbors = 8;
  // Descriptor rows the approximate search examines per query, shared among
  // the index's kd-forests by size (more: better recall, slower). Default 1024.
  int search_checks = 1024;
  // Assets by shortlist score that get the geometric check. Default 30.
  int verify_candidates = 30;
  // RANSAC samples per verified asset and level offset. Default 500.
  int ransac_iterations = 500;
  // A match is explained when the similarity maps the suspect point within
  // this many asset voxels of its asset point. Default 1.5.
  double inlier_voxels = 1.5;
  // Allowed scale of the suspect -> asset map. Default [0.5, 2].
  double min_scale = 0.5;
  double max_scale = 2;
  // Wall-time budget for one Rank, in seconds, checked between suspect
  // levels and verified candidates. Default 2.
  double time_budget_seconds = 2;
  // Worker threads per Rank (0 = all cores). Default 0.
  int threads = 0;
  Status Validate() const;
};

struct IdentifyCandidate {
  int64_t asset_id = 0;
  // Candidates are ranked by (inliers, votes), best first; `score` is
  // `inliers` (0 when not verified), the number a caller may threshold.
  double score = 0;
  // Suspect points (of at most max_query_descriptors at the winning level)
  // within one asset voxel of the asset's points under `transform`; 0 when
  // not verified. Not a ranking key: at the signature's coarse voxel a wrong
  // asset's smooth surface takes most of a suspect too (measured in
  // bench/identify_bench.cc), but it picks the pose among RANSAC's best.
  int fit_points = 0;
  // Matches explained by the best similarity (distinct suspect and asset
  // points); 0 when the candidate was not verified.
  int inliers = 0;
  // Shortlist score at the best level offset (soft votes, see above).
  double votes = 0;
  // Suspect level minus asset level of the winning comparison.
  int level_offset = 0;
  // Scale of the fitted suspect -> asset similarity (0 when not verified).
  double scale = 0;
  // That similarity, suspect coordinates -> asset coordinates (identity when
  // not verified): a first pose for the registration of a verification.
  AffineTransform transform;
  bool verified = false;
};

struct RankStats {
  double suspect_spacing = 0;  // median spacing of the suspect, its units
  int levels_described = 0;    // suspect levels described
  int levels_skipped = 0;      // too fine to be plausible (max_voxel_excess) or too coarse
  int queries = 0;             // suspect descriptors searched (over levels)
  int candidates_verified = 0;
  // Wall time of the whole call and of its three stages.
  double seconds = 0;
  double describe_seconds = 0;
  double search_seconds = 0;
  double verify_seconds = 0;
  // The time budget ended the search early: the ranking may then depend on
  // the machine's speed.
  bool budget_exhausted = false;
};

class AssetIndex {
 public:
  // kInvalidArgument for options out of range.
  static Result<AssetIndex> Create(const AssetIndexOptions& options);

  AssetIndex(AssetIndex&&) noexcept;
  AssetIndex& operator=(AssetIndex&&) noexcept;
  ~AssetIndex();

  // Takes the signature (the index keeps its descriptors and positions).
  // kAlreadyExists for a known id; kInvalidArgument when the signature fails
  // Validate() or was computed with other normal_neighbors or radius.
  // Amortised O(log) rebuilds per descriptor: new descriptors are searched by
  // brute force until 4096 accumulate, then folded into kd-forests (see
  // asset_index.cc). A bulk load of 1000 assets of 1000 descriptors takes
  // about 20 s on a busy 2-core machine (bench/identify_bench.cc).
  Status Add(int64_t asset_id, AssetSignature signature);
  // kNotFound for an unknown id. The asset's descriptors are skipped at once
  // and freed when a level is rebuilt.
  Status Remove(int64_t asset_id);

  // Assets in the index.
  size_t size() const;
  // Bytes held for descriptors, positions and trees (an estimate).
  size_t memory_bytes() const;

  // The `top_k` most likely sources of `suspect` (N x 3, any units), best
  // first (fewer when the index holds fewer assets or fewer got any vote).
  // An empty index gives an empty list. Errors: kInvalidArgument for top_k <
  // 1 or non-finite points; kFailedPrecondition for a degenerate suspect
  // (fewer than 3 points, all coincident, collinear or coplanar, mostly
  // duplicates, or too few points at every level: the message names the
  // rule); kCancelled when `progress` asks. Progress stage: "identify".
  // `stats`, when given, receives what the call did.
  Result<std::vector<IdentifyCandidate>> Rank(const Eigen::MatrixX3d& suspect, int top_k,
                                              const Progress& progress = {},
                                              RankStats* stats = nullptr) const;

 private:
  struct State;
  explicit AssetIndex(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace pointmark
