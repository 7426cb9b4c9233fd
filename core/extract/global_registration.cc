#include "core/extract/global_registration.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/extract/icp.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/normals.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"

// How RegisterGlobally works, step by step.
//
//  1. Downsample both clouds on a voxel grid. The original's voxel is
//     `voxel_fraction` of its bounding-box diagonal. The suspect's scale is
//     unknown, so its voxel is the original's times the ratio of the two
//     clouds' median nearest-neighbour spacings (a copy of the same scan has
//     the same number of points per unit of surface whatever its scale), the
//     ratio clamped to the allowed scale range. Thinned or resampled suspects
//     break this assumption (see weaknesses below).
//  2. PCA normals (k nearest) and sign-invariant FPFH descriptors
//     (core/extract/fpfh.h) at `feature_radius_voxels` voxels.
//  3. Correspondences: mutual nearest neighbours in descriptor space (exact,
//     brute force over the 33-D histograms); if fewer than 100 are mutual,
//     every suspect point's nearest original descriptor.
//  4. RANSAC over 3-correspondence samples. A sample is kept only if its three
//     edge-length ratios original / suspect agree within `ratio_tolerance`
//     and lie in the scale range (the scale is unknown, so lengths cannot be
//     compared directly) and its triangle is not degenerate; then the
//     closed-form similarity (Umeyama 1991) and its scale in [min_scale,
//     max_scale]; the score is the number of correspondences within
//     `inlier_voxels` original voxels. The 8 best distinct hypotheses are
//     kept, and also the 8 that put the most downsampled suspect points
//     within that distance of the original among those with at least a
//     quarter of the best inlier count (a small piece's right pose is often
//     not among the correspondences' favourites). A fixed-seed generator
//     makes the result a function of the input and the options, unless the
//     time budget ends the loop (reported as `budget_exhausted`). After `min_iterations` samples,
//     the loop stops when the best inlier ratio w makes `confidence` reached (iterations >= log(1 -
//     confidence) / log(1 - w^3)).
//  5. Each kept hypothesis is refitted (Umeyama) on its inliers and ranked by
//     the share of downsampled suspect points it puts within the inlier
//     distance of the original.
//  6. Scale trials: if the best explains fewer than `accept_inlier_ratio` of
//     the correspondences, steps 1-5 are repeated for the suspect at voxels
//     sqrt(2)^k times the spacing estimate (k = -1, -2, 1, -3, ..., inside
//     the scale range), see the options.
//  7. The kept hypotheses of every trial get a short ICP on 1000 suspect
//     points and compete on the share of them within 1.5 original spacings
//     of the full original (correspondence counts and voxel-scale fits alone
//     can prefer a wrong pose on a small overlap); poses whose scale left the
//     range are out.
//  8. Trimmed similarity ICP (core/extract/icp.h) against the full original,
//     on suspect points within 3, then 1 original voxels of the original
//     after the previous step (clutter away from the object is left out).
//
// Weaknesses: the suspect voxel assumes equal sampling density (thinned
// suspects and dense clutter mislead it; the scale trials recover most such
// cases at extra cost); large planar or near-symmetric regions give
// ambiguous descriptors; FPFH needs a few hundred downsampled points of
// genuine overlap.
//
// Cost (2 cores, RelWithDebInfo): 0.1-0.3 s for the bunny (35k points) or a
// 114k-point scan with the original's features precomputed; up to the budget
// (1.5 s, overshooting by the last trial's features and ICP) when noise or
// clutter trigger scale trials. Original features: about 0.1 s for 35k points.
//

namespace pointmark {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::string_view kStage = "global registration";
// Fewer mutual matches than this: use every suspect point's forward match.
constexpr size_t kMinMutualMatches = 100;
// A later scale trial replaces the best one when its inlier ratio is this
// many times higher.
constexpr double kTrialMargin = 1.5;
// RANSAC samples the first scale trial draws whatever the time budget.
constexpr int kMinIterations = 2048;
// Kept poses are compared after kProbeIterations of ICP on kProbePoints.
constexpr int kProbePoints = 1000;
// Suspect points (of the downsampled cloud) the second pool's fitness counts.
constexpr int kFitProbePoints = 128;
constexpr int kProbeIterations = 15;
// With more distinct kept poses than kFinalists, a cheaper probe (as many
// iterations on kScreenPoints) picks which kFinalists get the full one: the
// probe of every pose of every scale trial cost more than the RANSAC search.
// Fewer iterations (5) put a right pose of a single view behind wrong ones.
constexpr size_t kFinalists = 8;
constexpr int kScreenPoints = 250;

Status ValidateOptions(const GlobalRegistrationOptions& o) {
  const auto positive = [](double v) { return v > 0 && std::isfinite(v); };
  if (!positive(o.voxel_fraction) || !positive(o.feature_radius_voxels) ||
      !positive(o.inlier_voxels) || !positive(o.ratio_tolerance)) {
    return InvalidArgument(
        "voxel_fraction, feature_radius_voxels, inlier_voxels and ratio_tolerance must be > 0");
  }
  if (o.normal_neighbors < 3) {
    return InvalidArgument("normal_neighbors must be >= 3, got " +
                           std::to_string(o.normal_neighbors));
  }
  if (o.min_points < 3) {
    return InvalidArgument("min_points must be >= 3, got " + std::to_string(o.min_points));
  }
  if (!(positive(o.min_scale) && o.min_scale <= o.max_scale && std::isfinite(o.max_scale))) {
    return InvalidArgument("scale range must satisfy 0 < min_scale <= max_scale, got [" +
                           FormatNumber(o.min_scale) + ", " + FormatNumber(o.max_scale) + "]");
  }
  if (o.max_scale_trials < 1 || !(o.accept_inlier_ratio >= 0 && o.accept_inlier_ratio <= 1)) {
    return InvalidArgument("max_scale_trials must be >= 1 and accept_inlier_ratio in [0, 1]");
  }
  if (o.max_iterations < 1 || o.min_iterations < 0 || !(o.confidence > 0 && o.confidence < 1)) {
    return InvalidArgument(
        "max_iterations must be >= 1, min_iterations >= 0 and confidence in (0, 1)");
  }
  if (!(o.time_budget_seconds > 0)) {
    return InvalidArgument("time_budget_seconds must be > 0, got " +
                           FormatNumber(o.time_budget_seconds));
  }
  if (o.icp_iterations < 0 || !(o.trim_fraction > 0 && o.trim_fraction <= 1) ||
      o.max_icp_points < 4) {
    return InvalidArgument(
        "icp_iterations must be >= 0, trim_fraction in (0, 1], max_icp_points >= 4");
  }
  return Status::Ok();
}

DescribeOptions DescribeWith(const GlobalRegistrationOptions& o) {
  DescribeOptions d;
  d.normal_neighbors = o.normal_neighbors;
  d.feature_radius_voxels = o.feature_radius_voxels;
  d.min_points = o.min_points;
  d.threads = o.threads;
  return d;
}

// Index of the nearest row of `to` for every row of `from` (squared
// Euclidean distance over the descriptors; ties: the lowest index), and the
// reverse, by blocked matrix products.
void NearestDescriptors(const FpfhMatrix& from, const FpfhMatrix& to, std::vector<int>* forward,
                        std::vector<int>* backward) {
  const Eigen::Index nf = from.rows(), nt = to.rows();
  const Eigen::VectorXf to_norm = to.rowwise().squaredNorm();
  const Eigen::VectorXf from_norm = from.rowwise().squaredNorm();
  forward->assign(static_cast<size_t>(nf), 0);
  backward->assign(static_cast<size_t>(nt), 0);
  std::vector<float> best_back(static_cast<size_t>(nt), std::numeric_limits<float>::infinity());
  constexpr Eigen::Index kRows = 512;
  Eigen::MatrixXf d;
  for (Eigen::Index begin = 0; begin < nf; begin += kRows) {
    const Eigen::Index rows = std::min(kRows, nf - begin);
    d.noalias() = -2.0f * from.middleRows(begin, rows) * to.transpose();
    d.colwise() += from_norm.segment(begin, rows);
    d.rowwise() += to_norm.transpose();
    for (Eigen::Index r = 0; r < rows; ++r) {
      Eigen::Index arg = 0;
      d.row(r).minCoeff(&arg);
      (*forward)[static_cast<size_t>(begin + r)] = static_cast<int>(arg);
    }
    for (Eigen::Index c = 0; c < nt; ++c) {
      Eigen::Index arg = 0;
      const float value = d.col(c).minCoeff(&arg);
      if (value < best_back[static_cast<size_t>(c)]) {
        best_back[static_cast<size_t>(c)] = value;
        (*backward)[static_cast<size_t>(c)] = static_cast<int>(begin + arg);
      }
    }
  }
}

struct Match {
  int suspect;
  int original;
};

int CountInliers(const AffineTransform& t, const Eigen::Matrix3Xd& s, const Eigen::Matrix3Xd& o,
                 double inlier2, std::vector<int>* inliers) {
  const Eigen::Matrix3Xd moved = (t.linear * s).colwise() + t.translation;
  const Eigen::RowVectorXd d2 = (moved - o).colwise().squaredNorm();
  if (inliers) inliers->clear();
  int count = 0;
  for (Eigen::Index i = 0; i < d2.size(); ++i) {
    if (d2(i) <= inlier2) {
      ++count;
      if (inliers) inliers->push_back(static_cast<int>(i));
    }
  }
  return count;
}

// A RANSAC hypothesis and its number of inlier correspondences.
struct Hypothesis {
  AffineTransform transform;
  int inliers = 0;
  int fit = 0;  // downsampled suspect points it puts on the original (second pool only)
};
// Distinct hypotheses kept for the final choice.
constexpr size_t kHypotheses = 8;

// Inserts `h` into `top` (sorted by inliers, decreasing, at most
// kHypotheses): a hypothesis moving `probe` within `radius` of an existing
// one's image is the same pose, and only the better of the two stays.
void KeepHypothesis(const Hypothesis& h, const Eigen::Vector3d& probe, double radius,
                    std::vector<Hypothesis>* top, int Hypothesis::*score = &Hypothesis::inliers) {
  const auto same = [&](const Hypothesis& other) {
    // Three probe points: the centroid and two offsets, so rotations count.
    for (const Eigen::Vector3d& offset :
         {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10 * radius, 0, 0),
          Eigen::Vector3d(0, 10 * radius, 0)}) {
      const Eigen::Vector3d p = probe + offset;
      if ((h.transform.Apply(p) - other.transform.Apply(p)).norm() > radius) return false;
    }
    return true;
  };
  for (auto it = top->begin(); it != top->end(); ++it) {
    if (same(*it)) {
      if (h.*score <= (*it).*score) return;
      top->erase(it);
      break;
    }
  }
  auto at = std::find_if(top->begin(), top->end(),
                         [&](const Hypothesis& other) { return other.*score < h.*score; });
  top->insert(at, h);
  if (top->size() > kHypotheses) top->pop_back();
}

// `h` refitted on its inlier correspondences, a few rounds (the set can grow).
Hypothesis Refit(Hypothesis h, const Eigen::Matrix3Xd& ms, const Eigen::Matrix3Xd& mo,
                 double inlier2, const GlobalRegistrationOptions& options) {
  std::vector<int> inliers;
  h.inliers = CountInliers(h.transform, ms, mo, inlier2, &inliers);
  for (int round = 0; round < 3 && inliers.size() >= 3; ++round) {
    Eigen::Matrix3Xd from(3, static_cast<Eigen::Index>(inliers.size())), to(3, from.cols());
    for (size_t i = 0; i < inliers.size(); ++i) {
      from.col(static_cast<Eigen::Index>(i)) = ms.col(inliers[i]);
      to.col(static_cast<Eigen::Index>(i)) = mo.col(inliers[i]);
    }
    const AffineTransform refit = FitSimilarity(from, to);
    std::vector<int> next;
    const int count = CountInliers(refit, ms, mo, inlier2, &next);
    if (count < h.inliers ||
        !(refit.Scale() >= options.min_scale && refit.Scale() <= options.max_scale)) {
      break;
    }
    h = {refit, count};
    inliers = std::move(next);
  }
  return h;
}

// One registration attempt at suspect voxel `voxel`: descriptors,
// correspondences, RANSAC and the choice among the kept hypotheses.
struct Attempt {
  AffineTransform transform;
  Eigen::MatrixX3d points;  // the downsampled suspect
  double voxel = 0;
  int correspondences = 0;
  int inliers = 0;
  int iterations = 0;
  bool budget_exhausted = false;
  bool found = false;                  // some sample passed every check
  std::vector<Hypothesis> candidates;  // refitted, best coarse fitness first
  double describe_seconds = 0;         // time spent on the suspect's descriptors
  double InlierRatio() const {
    return correspondences > 0 ? static_cast<double>(inliers) / correspondences : 0;
  }
};

Result<Attempt> TryVoxel(const OriginalFeatures& features, const KdTree& sparse,
                         const Eigen::MatrixX3d& suspect, double voxel,
                         const GlobalRegistrationOptions& options, Clock::time_point start,
                         bool first_trial, const Progress& progress) {
  const Clock::time_point begin = Clock::now();
  PM_ASSIGN_OR_RETURN(DescribedCloud s,
                      DescribeCloud(suspect, voxel, DescribeWith(options), "suspect", progress));
  if (progress.Cancelled()) return Cancelled("global registration cancelled");
  Attempt result;
  result.voxel = voxel;
  result.describe_seconds = std::chrono::duration<double>(Clock::now() - begin).count();

  // Correspondences.
  std::vector<int> forward, backward;
  NearestDescriptors(s.fpfh, features.fpfh, &forward, &backward);
  std::vector<Match> matches;
  for (size_t i = 0; i < forward.size(); ++i) {
    if (backward[static_cast<size_t>(forward[i])] == static_cast<int>(i)) {
      matches.push_back({static_cast<int>(i), forward[i]});
    }
  }
  if (matches.size() < kMinMutualMatches) {
    matches.clear();
    for (size_t i = 0; i < forward.size(); ++i)
      matches.push_back({static_cast<int>(i), forward[i]});
  }
  const auto m = static_cast<Eigen::Index>(matches.size());
  result.correspondences = static_cast<int>(m);
  Eigen::Matrix3Xd ms(3, m), mo(3, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    ms.col(i) = s.points.row(matches[static_cast<size_t>(i)].suspect).transpose();
    mo.col(i) = features.points.row(matches[static_cast<size_t>(i)].original).transpose();
  }

  // RANSAC.
  const double inlier = options.inlier_voxels * features.voxel;
  const double inlier2 = inlier * inlier;
  const double low = options.min_scale / (1 + options.ratio_tolerance);
  const double high = options.max_scale * (1 + options.ratio_tolerance);
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<Eigen::Index> pick(0, m - 1);
  const Eigen::Vector3d centroid = ms.rowwise().mean();
  // The second pool's fitness is counted on a fixed subset: it is evaluated
  // for many samples.
  const Eigen::MatrixX3d fit_probe = StrideSample(s.points, kFitProbePoints);
  std::vector<Hypothesis> top;     // the best distinct hypotheses, most inliers first
  std::vector<Hypothesis> by_fit;  // the distinct ones putting most suspect points on the original
  long long needed = options.max_iterations;
  const double budget = options.time_budget_seconds;
  int iteration = 0;
  // The confidence rule stops early when a wrong pose collects many inliers
  // first; a floor of samples (cheap: each costs one pass over the matches)
  // gives the right one, with fewer, a chance to be kept too.
  needed = std::max<long long>(needed, options.min_iterations);
  for (; iteration < options.max_iterations && iteration < needed; ++iteration) {
    if (iteration % 256 == 0) {
      if (progress.Cancelled()) return Cancelled("global registration cancelled");
      // The first trial always draws kMinIterations samples, so a slow
      // machine (or a sanitizer build) still gets an answer.
      if ((!first_trial || iteration >= kMinIterations) &&
          std::chrono::duration<double>(Clock::now() - start).count() > budget) {
        result.budget_exhausted = true;
        break;
      }
    }
    const Eigen::Index a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    const double sab = (ms.col(a) - ms.col(b)).norm(), sbc = (ms.col(b) - ms.col(c)).norm(),
                 sca = (ms.col(c) - ms.col(a)).norm();
    const double oab = (mo.col(a) - mo.col(b)).norm(), obc = (mo.col(b) - mo.col(c)).norm(),
                 oca = (mo.col(c) - mo.col(a)).norm();
    // Degenerate triangles (short or flat) determine the rotation poorly.
    const double longest = std::max({oab, obc, oca});
    if (!(std::min({oab, obc, oca}) > 2 * inlier)) continue;
    const double area = (mo.col(b) - mo.col(a)).cross(mo.col(c) - mo.col(a)).norm();
    if (area < 0.1 * longest * longest) continue;
    if (!(sab > 0 && sbc > 0 && sca > 0)) continue;
    const double r1 = oab / sab, r2 = obc / sbc, r3 = oca / sca;
    const double rmin = std::min({r1, r2, r3}), rmax = std::max({r1, r2, r3});
    if (rmin < low || rmax > high || rmax > (1 + options.ratio_tolerance) * rmin) continue;
    Eigen::Matrix3d from, to;
    from << ms.col(a), ms.col(b), ms.col(c);
    to << mo.col(a), mo.col(b), mo.col(c);
    const AffineTransform t = FitSimilarity(from, to);
    const double scale = t.Scale();
    if (!(scale >= options.min_scale && scale <= options.max_scale)) continue;
    const int count = CountInliers(t, ms, mo, inlier2, nullptr);
    if (count < 3) continue;
    // The second pool: poses with fewer inliers that put more of the suspect
    // on the original (a small piece's right pose is often not among the
    // pairs' favourites).
    if (!top.empty() && 4 * count >= top.front().inliers) {
      const Eigen::VectorXd d2 = NearestDistances2(sparse, t.Apply(fit_probe));
      const int fit = static_cast<int>((d2.array() <= inlier2).count());
      if (by_fit.size() < kHypotheses || fit > by_fit.back().fit) {
        KeepHypothesis({t, count, fit}, centroid, 2 * inlier, &by_fit, &Hypothesis::fit);
      }
    }
    if (top.size() == kHypotheses && count <= top.back().inliers) continue;
    const bool new_best = top.empty() || count > top.front().inliers;
    KeepHypothesis({t, count}, centroid, 2 * inlier, &top);
    if (new_best) {
      const double w = static_cast<double>(count) / static_cast<double>(m);
      const double miss = 1 - w * w * w;
      if (miss <= 0) {
        needed = iteration + 1;
      } else {
        const double n = std::log(1 - options.confidence) / std::log(miss);
        needed = static_cast<long long>(std::min<double>(n, options.max_iterations)) + 1;
      }
      needed = std::max<long long>(needed, options.min_iterations);
    }
  }
  result.iterations = iteration;
  if (top.empty()) return result;
  result.found = true;
  // Each kept hypothesis refitted on its inliers and ranked by the share of
  // downsampled suspect points it puts on the original (correspondence
  // counts alone can prefer a wrong pose on small overlaps); the caller
  // decides among them at full resolution.
  std::vector<std::pair<double, Hypothesis>> ranked;
  for (const Hypothesis& h : by_fit) top.push_back(h);
  for (const Hypothesis& h : top) {
    Hypothesis refined = Refit(h, ms, mo, inlier2, options);
    const Eigen::VectorXd d2 = NearestDistances2(sparse, refined.transform.Apply(s.points));
    const double fitness =
        static_cast<double>((d2.array() <= inlier2).count()) / static_cast<double>(d2.size());
    ranked.emplace_back(fitness, refined);
  }
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  result.transform = ranked.front().second.transform;
  result.inliers = ranked.front().second.inliers;
  for (const auto& [fitness, h] : ranked) result.candidates.push_back(h);
  result.points = std::move(s.points);
  return result;
}

}  // namespace

Result<OriginalFeatures> ComputeOriginalFeatures(const Eigen::MatrixX3d& original,
                                                 const GlobalRegistrationOptions& options) {
  PM_RETURN_IF_ERROR(ValidateOptions(options));
  PM_RETURN_IF_ERROR(CheckDescribable(original, "original"));
  OriginalFeatures out;
  out.voxel = options.voxel_fraction * ComputeBoundingBox(original).Diagonal();
  PM_ASSIGN_OR_RETURN(KdTree full, KdTree::Build(original));
  out.spacing = MedianSpacing(full);
  if (!(out.spacing > 0)) return FailedPrecondition("original: most points are duplicates");
  PM_ASSIGN_OR_RETURN(DescribedCloud f,
                      DescribeCloud(original, out.voxel, DescribeWith(options), "original"));
  out.points = std::move(f.points);
  out.fpfh = std::move(f.fpfh);
  return out;
}

Result<GlobalRegistrationResult> RegisterGlobally(const Eigen::MatrixX3d& original,
                                                  const Eigen::MatrixX3d& suspect,
                                                  const GlobalRegistrationOptions& options,
                                                  const Progress& progress) {
  PM_ASSIGN_OR_RETURN(OriginalFeatures features, ComputeOriginalFeatures(original, options));
  return RegisterGlobally(original, features, suspect, options, progress);
}

Result<GlobalRegistrationResult> RegisterGlobally(const Eigen::MatrixX3d& original,
                                                  const OriginalFeatures& features,
                                                  const Eigen::MatrixX3d& suspect,
                                                  const GlobalRegistrationOptions& options,
                                                  const Progress& progress) {
  const Clock::time_point start = Clock::now();
  PM_RETURN_IF_ERROR(ValidateOptions(options));
  if (features.points.rows() < 3 || features.fpfh.rows() != features.points.rows() ||
      !(features.voxel > 0) || !(features.spacing > 0)) {
    return InvalidArgument(
        "original features are empty or inconsistent: " + std::to_string(features.points.rows()) +
        " points, " + std::to_string(features.fpfh.rows()) + " descriptors");
  }
  if (original.rows() < 4 || !original.allFinite()) {
    return InvalidArgument("original needs at least 4 finite points, got " +
                           std::to_string(original.rows()) + " rows");
  }
  PM_RETURN_IF_ERROR(CheckDescribable(suspect, "suspect"));
  progress.Report(kStage, 0);

  GlobalRegistrationResult result;
  result.original_points = static_cast<int>(features.points.rows());
  // Suspect voxel: the original's scaled by the spacing ratio (see header).
  {
    PM_ASSIGN_OR_RETURN(KdTree full, KdTree::Build(suspect));
    const double spacing = MedianSpacing(full);
    if (!(spacing > 0)) return FailedPrecondition("suspect: most points are duplicates");
    const double ratio =
        std::clamp(spacing / features.spacing, 1 / options.max_scale, 1 / options.min_scale);
    result.suspect_voxel = features.voxel * ratio;
  }
  PM_ASSIGN_OR_RETURN(KdTree sparse, KdTree::Build(features.points));
  // Suspect voxel candidates: the spacing estimate first, then steps of
  // sqrt(2) around it (smaller first: thinning only inflates the estimate),
  // inside the allowed scale range.
  std::vector<double> ratios = {result.suspect_voxel / features.voxel};
  for (const int step : {-1, -2, 1, -3, -4, 2, 3, 4}) {
    const double ratio = ratios.front() * std::pow(2.0, 0.5 * step);
    if (ratio >= 1 / options.max_scale * (1 - 1e-9) &&
        ratio <= 1 / options.min_scale * (1 + 1e-9)) {
      ratios.push_back(ratio);
    }
  }
  if (static_cast<int>(ratios.size()) > options.max_scale_trials)
    ratios.resize(options.max_scale_trials);
  Attempt best;
  // Every trial's kept poses, with the trial's downsampled suspect: the
  // final choice (below) is made among all of them at full resolution.
  struct Pooled {
    Hypothesis hypothesis;
    size_t trial;
  };
  std::vector<Pooled> pooled;
  std::vector<Eigen::MatrixX3d> trial_points;
  std::vector<double> trial_voxels;
  for (size_t trial = 0; trial < ratios.size(); ++trial) {
    Result<Attempt> attempt = TryVoxel(features, sparse, suspect, features.voxel * ratios[trial],
                                       options, start, trial == 0, progress);
    if (!attempt.ok()) {
      // Later trials may downsample too coarsely; only the first one's error is the caller's.
      if (trial == 0 || attempt.status().code() == StatusCode::kCancelled) return attempt.status();
      continue;
    }
    result.iterations += attempt->iterations;
    result.scale_trials = static_cast<int>(trial) + 1;
    const bool exhausted = attempt->budget_exhausted;
    const double describe_seconds = attempt->describe_seconds;
    if (attempt->found) {
      for (const Hypothesis& h : attempt->candidates) pooled.push_back({h, trial_points.size()});
      trial_points.push_back(attempt->points);
      trial_voxels.push_back(attempt->voxel);
    }
    // A later trial must explain clearly more: the spacing estimate is the prior.
    if (attempt->found &&
        (!best.found || attempt->InlierRatio() > kTrialMargin * best.InlierRatio())) {
      best = std::move(attempt).value();
    }
    if (exhausted) {
      result.budget_exhausted = true;
      break;
    }
    if (best.found && best.InlierRatio() >= options.accept_inlier_ratio) break;
    // Start another trial only in the first half of the budget, and only if
    // its descriptors (up to twice this trial's: smaller voxels) fit in it:
    // they cannot be interrupted.
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (elapsed > 0.5 * options.time_budget_seconds ||
        elapsed + 2 * describe_seconds > options.time_budget_seconds) {
      result.budget_exhausted = true;
      break;
    }
  }
  if (!best.found) {
    return FailedPrecondition("global registration found no consistent sample in " +
                              std::to_string(result.iterations) + " iterations");
  }
  result.suspect_voxel = best.voxel;
  result.suspect_points = static_cast<int>(best.points.rows());
  result.correspondences = best.correspondences;
  result.inliers = best.inliers;
  const AffineTransform initial = best.transform;
  const double inlier2 = std::pow(options.inlier_voxels * features.voxel, 2);
  progress.Report(kStage, 0.7);

  // Trimmed similarity ICP on the suspect points near the original: a wide
  // gate, then a narrow one.
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(original));
  const Eigen::MatrixX3d sample = StrideSample(suspect, options.max_icp_points);
  IcpOptions icp;
  icp.model = IcpModel::kSimilarity;
  icp.iterations = options.icp_iterations;
  icp.trim_fraction = options.trim_fraction;
  icp.max_scale_change = 1.2;
  Eigen::MatrixX3d near;
  const auto refine = [&](const Eigen::MatrixX3d& points, AffineTransform t,
                          const IcpOptions& o) -> Result<AffineTransform> {
    for (const double gate : {3.0, 1.0}) {
      near = NearRows(tree, points, t, gate * features.voxel);
      if (near.rows() < 4 || o.iterations == 0) break;
      PM_ASSIGN_OR_RETURN(IcpResult refined, RefineByIcp(tree, near, t, o, progress));
      t = refined.transform;
    }
    return t;
  };
  // The kept poses, each after a short ICP on a small sample, compete on the
  // share of that sample within 1.5 original spacings: the full-resolution
  // surface separates poses that agree at the voxel scale.
  AffineTransform current = initial;
  size_t chosen_trial = trial_points.size() - 1;
  for (size_t t = 0; t < trial_voxels.size(); ++t) {
    if (trial_voxels[t] == best.voxel) chosen_trial = t;
  }
  if (pooled.size() > 1) {
    const double fine2 = std::pow(1.5 * features.spacing, 2);
    // The pose after a short ICP on `points` from `start`, and the share of
    // `points` within 1.5 original spacings; nothing outside the scale range.
    const auto probe_share = [&](const Eigen::MatrixX3d& points, const AffineTransform& start)
        -> Result<std::optional<std::pair<double, AffineTransform>>> {
      IcpOptions quick = icp;
      quick.iterations = std::min(icp.iterations, kProbeIterations);
      PM_ASSIGN_OR_RETURN(AffineTransform t, refine(points, start, quick));
      const double scale = t.Scale();
      if (!(scale >= options.min_scale / kScaleSlack && scale <= options.max_scale * kScaleSlack))
        return std::optional<std::pair<double, AffineTransform>>();
      const Eigen::VectorXd d2 = NearestDistances2(tree, t.Apply(points));
      const double share =
          static_cast<double>((d2.array() <= fine2).count()) / static_cast<double>(d2.size());
      return std::optional<std::pair<double, AffineTransform>>({share, t});
    };
    // Two pools and several trials often keep one pose twice; a repeat would
    // only lose the tie to its first.
    std::vector<size_t> finalists;
    for (size_t i = 0; i < pooled.size(); ++i) {
      const AffineTransform& t = pooled[i].hypothesis.transform;
      const bool repeat = std::any_of(finalists.begin(), finalists.end(), [&](size_t j) {
        const AffineTransform& u = pooled[j].hypothesis.transform;
        return t.linear == u.linear && t.translation == u.translation;
      });
      if (!repeat) finalists.push_back(i);
    }
    // Beyond kFinalists, the cheap probe keeps the best (a pose it rejects is
    // dropped, ties go to the earlier pose), in their kept order.
    if (finalists.size() > kFinalists) {
      const Eigen::MatrixX3d screen = StrideSample(suspect, kScreenPoints);
      std::vector<std::pair<double, size_t>> scored;
      for (const size_t i : finalists) {
        PM_ASSIGN_OR_RETURN(auto got, probe_share(screen, pooled[i].hypothesis.transform));
        if (got) scored.emplace_back(got->first, i);
      }
      std::stable_sort(scored.begin(), scored.end(),
                       [](const auto& a, const auto& b) { return a.first > b.first; });
      if (scored.size() > kFinalists) scored.resize(kFinalists);
      finalists.clear();
      for (const auto& [share, i] : scored) finalists.push_back(i);
      std::sort(finalists.begin(), finalists.end());
    }
    const Eigen::MatrixX3d probe = StrideSample(suspect, kProbePoints);
    double best_share = -1;
    for (const size_t i : finalists) {
      const Pooled& p = pooled[i];
      PM_ASSIGN_OR_RETURN(auto got, probe_share(probe, p.hypothesis.transform));
      if (got && got->first > best_share) {
        best_share = got->first;
        current = got->second;
        result.inliers = p.hypothesis.inliers;
        chosen_trial = p.trial;
      }
    }
  }
  PM_ASSIGN_OR_RETURN(current, refine(sample, current, icp));
  result.suspect_to_original = current;
  if (near.rows() > 0) {
    result.rms = TrimmedRms(NearestDistances2(tree, current.Apply(near)), options.trim_fraction);
  }
  result.suspect_voxel = trial_voxels[chosen_trial];
  result.suspect_points = static_cast<int>(trial_points[chosen_trial].rows());
  const Eigen::VectorXd d2 = NearestDistances2(tree, current.Apply(trial_points[chosen_trial]));
  result.fitness =
      static_cast<double>((d2.array() <= inlier2).count()) / static_cast<double>(d2.size());
  progress.Report(kStage, 1);
  return result;
}

}  // namespace pointmark
