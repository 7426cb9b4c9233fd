#include "core/extract/registration.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include <Eigen/SVD>

#include "core/extract/icp.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"

namespace pointmark {
namespace {

// Budget a whitened search needs left to start (it gets at least 0.5 s once
// started).
constexpr double kMinWhitenedSeconds = 0.25;

// The PCA alignments of the suspect onto the original: centroid to centroid,
// suspect axes onto original axes with each of the 4 sign patterns that keep
// the frame right-handed, scaled by the ratio of the spreads.
std::vector<AffineTransform> PcaCandidates(const Eigen::MatrixX3d& original,
                                           const Eigen::MatrixX3d& suspect, bool allow_scale) {
  const PcaFrame o = ComputePcaFrame(original);
  const PcaFrame s = ComputePcaFrame(suspect);
  double scale = 1;
  if (allow_scale && s.eigenvalues.sum() > 0) {
    scale = std::sqrt(o.eigenvalues.sum() / s.eigenvalues.sum());
  }
  static constexpr std::array<std::array<double, 3>, 4> kSigns = {
      {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}}};
  std::vector<AffineTransform> out;
  for (const auto& sign : kSigns) {
    const Eigen::Vector3d d(sign[0], sign[1], sign[2]);
    AffineTransform t;
    t.linear = scale * o.axes * d.asDiagonal() * s.axes.transpose();
    t.translation = o.centroid - t.linear * s.centroid;
    out.push_back(t);
  }
  return out;
}

Status ValidateOptions(const RegistrationOptions& o) {
  if (o.icp_iterations < 0) {
    return InvalidArgument("icp_iterations must be >= 0, got " + std::to_string(o.icp_iterations));
  }
  if (!(o.trim_fraction > 0 && o.trim_fraction <= 1)) {
    return InvalidArgument("trim_fraction must be in (0, 1], got " +
                           std::to_string(o.trim_fraction));
  }
  if (!(o.max_scale_change >= 1)) {
    return InvalidArgument("max_scale_change must be >= 1, got " +
                           std::to_string(o.max_scale_change));
  }
  if (o.max_icp_points < 4 || o.max_candidate_points < 4) {
    return InvalidArgument("max_icp_points and max_candidate_points must be >= 4, got " +
                           std::to_string(o.max_icp_points) + " and " +
                           std::to_string(o.max_candidate_points));
  }
  if (o.candidate_iterations < 0) {
    return InvalidArgument("candidate_iterations must be >= 0, got " +
                           std::to_string(o.candidate_iterations));
  }
  if (!(o.identity_accept_spacing >= 0) || !(o.identity_accept_distance >= 0) ||
      !(o.overlap_spacing > 0)) {
    return InvalidArgument(
        "identity_accept_spacing and identity_accept_distance must be >= 0, overlap_spacing > 0");
  }
  if (!(o.overlap_margin >= 0 && o.overlap_margin < 1) ||
      !(o.residual_margin > 0 && o.residual_margin <= 1)) {
    return InvalidArgument("overlap_margin must be in [0, 1) and residual_margin in (0, 1], got " +
                           FormatNumber(o.overlap_margin) + " and " +
                           FormatNumber(o.residual_margin));
  }
  if (!(o.global_overlap >= 0 && o.global_overlap <= 1) ||
      !(o.affine_overlap >= 0 && o.affine_overlap <= 1) || !(o.affine_residual >= 0)) {
    return InvalidArgument(
        "global_overlap and affine_overlap must be in [0, 1] and affine_residual >= 0");
  }
  if (!(o.max_anisotropy >= 1)) {
    return InvalidArgument("max_anisotropy must be >= 1, got " + FormatNumber(o.max_anisotropy));
  }
  return Status::Ok();
}

struct Candidate {
  AffineTransform transform;
  double score = std::numeric_limits<double>::infinity();
};

// Screens `initials` with a small sample and few iterations; the score is the
// trimmed RMS measured in suspect units (divided by the candidate's scale), so
// that shrinking the suspect into a dense corner of the original cannot win.
Result<Candidate> BestCandidate(const KdTree& tree, const Eigen::MatrixX3d& sample,
                                const std::vector<AffineTransform>& initials, const IcpOptions& icp,
                                const Progress& progress) {
  Candidate best;
  for (const AffineTransform& initial : initials) {
    PM_ASSIGN_OR_RETURN(IcpResult refined, RefineByIcp(tree, sample, initial, icp, progress));
    const double score = refined.rms / refined.transform.Scale();
    if (score < best.score) best = {refined.transform, score};
  }
  return best;
}

// A registration hypothesis and its geometry on a fixed sample of the suspect.
struct Hypothesis {
  AffineTransform transform;
  std::string method;
  double overlap = 0;  // share of the sample within the overlap radius
  double rms = std::numeric_limits<double>::infinity();  // over those points
};

Hypothesis Measure(const KdTree& tree, const Eigen::MatrixX3d& sample,
                   const AffineTransform& transform, std::string method, double radius) {
  Hypothesis h{transform, std::move(method)};
  const Eigen::VectorXd d2 = NearestDistances2(tree, transform.Apply(sample));
  double sum = 0;
  Eigen::Index inside = 0;
  for (Eigen::Index i = 0; i < d2.size(); ++i) {
    if (d2(i) <= radius * radius) {
      sum += d2(i);
      ++inside;
    }
  }
  h.overlap =
      static_cast<double>(inside) / static_cast<double>(std::max<Eigen::Index>(1, d2.size()));
  if (inside > 0) h.rms = std::sqrt(sum / static_cast<double>(inside));
  return h;
}

// The geometric choice between hypotheses: `challenger` replaces the simpler
// `incumbent` only when it explains clearly more of the suspect, or as much
// with a clearly smaller residual.
bool Better(const Hypothesis& challenger, const Hypothesis& incumbent,
            const RegistrationOptions& o) {
  if (challenger.overlap > incumbent.overlap + o.overlap_margin) return true;
  return challenger.overlap >= incumbent.overlap - o.overlap_margin &&
         challenger.rms < o.residual_margin * incumbent.rms;
}

// ICP restricted to the suspect points near the original (a wide gate, then
// a narrow one), so clutter and the parts the original lacks do not pull.
Result<AffineTransform> RefineNear(const KdTree& tree, const Eigen::MatrixX3d& sample,
                                   const AffineTransform& initial, const IcpOptions& icp,
                                   double radius, const Progress& progress) {
  AffineTransform current = initial;
  for (const double gate : {6.0, 2.0}) {
    const Eigen::MatrixX3d near = NearRows(tree, sample, current, gate * radius);
    if (near.rows() < 4 || icp.iterations == 0) break;
    PM_ASSIGN_OR_RETURN(IcpResult refined, RefineByIcp(tree, near, current, icp, progress));
    current = refined.transform;
  }
  return current;
}

// The largest / smallest singular value of `linear`, over `scale`.
bool WithinAnisotropy(const Eigen::Matrix3d& linear, double scale, double limit) {
  const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(linear).singularValues();
  return sv.maxCoeff() <= limit * scale && sv.minCoeff() >= scale / limit;
}

// x -> C^(-1/2) (x - centroid) for the covariance C of `points`: the affine
// normal form. Two affine copies of one shape differ by a rotation after it.
struct Whitening {
  AffineTransform to_white;
  AffineTransform from_white;
};

Result<Whitening> Whiten(const Eigen::MatrixX3d& points, std::string_view which) {
  const PcaFrame f = ComputePcaFrame(points);
  if (!(f.eigenvalues(2) > 1e-12 * f.eigenvalues(0))) {
    return FailedPrecondition(std::string(which) + " is flat: no affine normal form");
  }
  const Eigen::Vector3d root = f.eigenvalues.cwiseSqrt();
  Whitening w;
  w.to_white.linear = f.axes * root.cwiseInverse().asDiagonal() * f.axes.transpose();
  w.to_white.translation = -w.to_white.linear * f.centroid;
  w.from_white.linear = f.axes * root.asDiagonal() * f.axes.transpose();
  w.from_white.translation = f.centroid;
  return w;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

std::string_view RegistrationModeName(RegistrationMode mode) {
  switch (mode) {
    case RegistrationMode::kAuto:
      return "auto";
    case RegistrationMode::kPca:
      return "pca";
    case RegistrationMode::kGlobal:
      return "global";
    case RegistrationMode::kIcp:
      return "icp";
    case RegistrationMode::kAffine:
      return "affine";
    case RegistrationMode::kNone:
      return "none";
  }
  return "unknown";
}

Result<RegistrationMode> ParseRegistrationMode(std::string_view name) {
  if (name.empty()) return RegistrationMode::kAuto;
  for (RegistrationMode mode :
       {RegistrationMode::kAuto, RegistrationMode::kPca, RegistrationMode::kGlobal,
        RegistrationMode::kIcp, RegistrationMode::kAffine, RegistrationMode::kNone}) {
    if (name == RegistrationModeName(mode)) return mode;
  }
  return InvalidArgument("unknown registration '" + std::string(name) +
                         "': expected auto, pca, global, icp, affine or none");
}

Result<AffineTransform> FitAffine(const std::vector<Correspondence>& pairs) {
  if (pairs.size() < 4) {
    return InvalidArgument("affine registration needs at least 4 correspondences, got " +
                           std::to_string(pairs.size()));
  }
  Eigen::MatrixX3d from(static_cast<Eigen::Index>(pairs.size()), 3);
  Eigen::MatrixX3d to(from.rows(), 3);
  for (size_t i = 0; i < pairs.size(); ++i) {
    from.row(static_cast<Eigen::Index>(i)) = pairs[i].suspect.transpose();
    to.row(static_cast<Eigen::Index>(i)) = pairs[i].original.transpose();
  }
  Result<AffineTransform> fit = FitAffineLeastSquares(from, to);
  if (!fit.ok()) return fit.status().WithContext("affine registration");
  return fit;
}

Result<std::vector<Correspondence>> ParseCorrespondences(std::string_view text) {
  std::vector<Correspondence> out;
  int line_number = 0;
  while (!text.empty()) {
    ++line_number;
    const size_t end = text.find('\n');
    std::string_view line = text.substr(0, end);
    text = end == std::string_view::npos ? std::string_view() : text.substr(end + 1);
    if (const size_t hash = line.find('#'); hash != std::string_view::npos) {
      line = line.substr(0, hash);
    }
    std::array<double, 6> values{};
    int count = 0;
    size_t pos = 0;
    const auto is_separator = [](char c) {
      return c == ' ' || c == '\t' || c == '\r' || c == ',' || c == '\v' || c == '\f';
    };
    while (true) {
      while (pos < line.size() && is_separator(line[pos])) ++pos;
      if (pos == line.size()) break;
      size_t token_end = pos;
      while (token_end < line.size() && !is_separator(line[token_end])) ++token_end;
      const std::string_view token = line.substr(pos, token_end - pos);
      pos = token_end;
      double value = 0;
      const char* first = token.data();
      if (!token.empty() && token.front() == '+') ++first;  // from_chars rejects '+'
      const auto [ptr, ec] = std::from_chars(first, token.data() + token.size(), value);
      if (ec != std::errc() || ptr != token.data() + token.size()) {
        return InvalidArgument("line " + std::to_string(line_number) + ": " + Quote(token) +
                               " is not a number");
      }
      if (!std::isfinite(value)) {
        return InvalidArgument("line " + std::to_string(line_number) + ": " + Quote(token) +
                               " is not finite");
      }
      if (count < 6) values[static_cast<size_t>(count)] = value;
      ++count;
    }
    if (count == 0) continue;
    if (count != 6) {
      return InvalidArgument("line " + std::to_string(line_number) +
                             ": expected 6 numbers (ox oy oz sx sy sz), got " +
                             std::to_string(count));
    }
    out.push_back({Eigen::Vector3d(values[0], values[1], values[2]),
                   Eigen::Vector3d(values[3], values[4], values[5])});
  }
  return out;
}

namespace {

// The state kAuto and kGlobal share while they try hypotheses.
class HypothesisSearch {
 public:
  HypothesisSearch(const Eigen::MatrixX3d& original, const KdTree& tree,
                   const Eigen::MatrixX3d& suspect, const RegistrationOptions& options,
                   double spacing, const Progress& progress)
      : original_(original),
        tree_(tree),
        suspect_(suspect),
        options_(options),
        radius_(options.overlap_spacing * spacing),
        progress_(progress),
        min_scale_(options.global.min_scale / kScaleSlack),
        max_scale_(options.global.max_scale * kScaleSlack),
        screen_(StrideSample(suspect, options.max_candidate_points)),
        sample_(StrideSample(suspect, options.max_icp_points)) {
    similarity_.model = options.allow_scale ? IcpModel::kSimilarity : IcpModel::kRigid;
    similarity_.iterations = options.icp_iterations;
    similarity_.trim_fraction = options.trim_fraction;
    similarity_.max_scale_change = options.max_scale_change;
  }

  const Eigen::MatrixX3d& screen() const { return screen_; }
  Hypothesis MeasureOnSample(const AffineTransform& t, std::string method) const {
    return Measure(tree_, sample_, t, std::move(method), radius_);
  }
  // A global or hinted pose refined outside the global search's scale range
  // (a collapse into a small blob can lie near any surface) explains
  // nothing. PCA poses take their scale from the spreads and the identity has
  // 1; ICP's scale guard bounds both.
  Hypothesis BoundedIfGlobal(Hypothesis h) const {
    const bool searched = h.method.rfind("global", 0) == 0 || h.method.rfind("hint", 0) == 0;
    return searched ? Bounded(std::move(h)) : h;
  }
  Hypothesis Bounded(Hypothesis h) const {
    const double scale = h.transform.Scale();
    if (!(scale >= min_scale_ && scale <= max_scale_)) {
      h.overlap = 0;
      h.rms = std::numeric_limits<double>::infinity();
    }
    return h;
  }
  bool budget_exhausted() const { return budget_exhausted_; }
  void MarkBudgetExhausted() { budget_exhausted_ = true; }
  double radius() const { return radius_; }
  // As many points as the original (within 10 %): a whole copy, which the
  // affine normal form suits.
  bool WholeCopySize() const {
    const double ratio =
        static_cast<double>(suspect_.rows()) / static_cast<double>(original_.rows());
    return ratio >= 0.9 && ratio <= 1.1;
  }
  const std::string& note() const { return note_; }

  // The best PCA sign candidate after screening ICP.
  Result<Hypothesis> Pca() {
    IcpOptions quick = similarity_;
    quick.iterations = options_.candidate_iterations;
    PM_ASSIGN_OR_RETURN(
        Candidate pca,
        BestCandidate(tree_, screen_, PcaCandidates(original_, suspect_, options_.allow_scale),
                      quick, progress_));
    return Measure(tree_, screen_, pca.transform, "pca+icp", radius_);
  }

  // The global registration's pose, or nothing (with a note) when it finds
  // none: a failure here is an absent hypothesis, not an error of the call.
  Result<std::optional<Hypothesis>> Global() {
    const OriginalFeatures* features = options_.original_features;
    OriginalFeatures computed;
    if (features == nullptr) {
      Result<OriginalFeatures> made = ComputeOriginalFeatures(original_, options_.global);
      if (!made.ok()) return Skip("original", made.status());
      computed = std::move(made).value();
      features = &computed;
    }
    Result<GlobalRegistrationResult> g =
        RegisterGlobally(original_, *features, suspect_, options_.global, progress_);
    if (!g.ok()) return Skip("global registration", g.status());
    budget_exhausted_ |= g->budget_exhausted;
    return std::optional<Hypothesis>(
        Bounded(Measure(tree_, screen_, g->suspect_to_original, "global+icp", radius_)));
  }

  // Similarity ICP near the original from `h`, measured on the ICP sample.
  Result<Hypothesis> Refine(const Hypothesis& h) {
    PM_ASSIGN_OR_RETURN(AffineTransform t,
                        RefineNear(tree_, sample_, h.transform, similarity_, radius_, progress_));
    return BoundedIfGlobal(MeasureOnSample(t, h.method));
  }

  // Affine ICP from `h`, or nothing when the guard rejects the result.
  Result<std::optional<Hypothesis>> AffineFrom(const Hypothesis& h, std::string method) {
    IcpOptions affine = similarity_;
    affine.model = IcpModel::kAffine;
    affine.max_scale_change = options_.max_anisotropy;
    PM_ASSIGN_OR_RETURN(AffineTransform t,
                        RefineNear(tree_, sample_, h.transform, affine, radius_, progress_));
    if (!WithinAnisotropy(t.linear, h.transform.Scale(), options_.max_anisotropy)) {
      return std::optional<Hypothesis>();
    }
    return std::optional<Hypothesis>(BoundedIfGlobal(MeasureOnSample(t, std::move(method))));
  }

  // Global registration between the two clouds in their affine normal forms
  // (rotation only), then affine ICP; nothing when either is flat or no pose
  // is found.
  Result<std::optional<Hypothesis>> WhitenedGlobal(double budget_seconds) {
    Result<Whitening> wo = Whiten(original_, "original");
    if (!wo.ok()) return Skip("whitened registration", wo.status());
    Result<Whitening> ws = Whiten(suspect_, "suspect");
    if (!ws.ok()) return Skip("whitened registration", ws.status());
    GlobalRegistrationOptions g = options_.global;
    g.min_scale = 0.8;  // both normal forms have unit covariance
    g.max_scale = 1.25;
    g.time_budget_seconds = budget_seconds;
    const Eigen::MatrixX3d white_original = wo->to_white.Apply(original_);
    Result<GlobalRegistrationResult> r =
        RegisterGlobally(white_original, ws->to_white.Apply(suspect_), g, progress_);
    if (!r.ok()) return Skip("whitened registration", r.status());
    budget_exhausted_ |= r->budget_exhausted;
    const AffineTransform t = wo->from_white.Compose(r->suspect_to_original).Compose(ws->to_white);
    Hypothesis start{t, "whitened-global"};
    return AffineFrom(start, "whitened-global+affine-icp");
  }

 private:
  // A failed hypothesis is absent, not an error of the call (except cancelling).
  Result<std::optional<Hypothesis>> Skip(std::string_view what, const Status& status) {
    if (status.code() == StatusCode::kCancelled) return status;
    if (note_.empty()) note_ = std::string(what) + ": " + std::string(status.message());
    return std::optional<Hypothesis>();
  }

  const Eigen::MatrixX3d& original_;
  const KdTree& tree_;
  const Eigen::MatrixX3d& suspect_;
  const RegistrationOptions& options_;
  const double radius_;
  const Progress& progress_;
  const double min_scale_, max_scale_;
  const Eigen::MatrixX3d screen_;
  const Eigen::MatrixX3d sample_;
  IcpOptions similarity_;
  bool budget_exhausted_ = false;
  std::string note_;
};

// kAuto without correspondences and kGlobal: the hypotheses in order of cost
// (see the header), each compared with the incumbent by Better().
Result<Hypothesis> SearchHypotheses(HypothesisSearch& search, const RegistrationOptions& options,
                                    const Progress& progress) {
  const auto start = std::chrono::steady_clock::now();
  std::optional<Hypothesis> best;
  const auto consider = [&](const Hypothesis& h) {
    if (!best || Better(h, *best, options)) best = h;
  };
  // Affine hypotheses only when the similarity leaves the overlapping points
  // loosely on the surface: a tight fit of part of the suspect is a crop or
  // clutter, not a stretch.
  const auto looks_stretched = [&] {
    return options.mode == RegistrationMode::kAuto && best->overlap < options.affine_overlap &&
           best->rms > options.affine_residual * search.radius();
  };
  const auto affine_name = [](const Hypothesis& h) {
    return h.method.substr(0, h.method.find('+')) + "+affine-icp";
  };
  if (options.mode != RegistrationMode::kGlobal) {
    PM_ASSIGN_OR_RETURN(Hypothesis pca, search.Pca());
    consider(pca);
    // Affine ICP from the PCA pose is cheap and often enough for a stretched
    // whole copy: try it before the costlier global search.
    if (looks_stretched()) {
      PM_ASSIGN_OR_RETURN(std::optional<Hypothesis> affine,
                          search.AffineFrom(*best, affine_name(*best)));
      if (affine) consider(*affine);
    }
  }
  bool whitened_tried = false;
  const auto try_whitened = [&]() -> Status {
    whitened_tried = true;
    const double left = options.global.time_budget_seconds - Seconds(start);
    // After a search that spent the budget (a suspect that is not this
    // original, most often), no second search: its descriptors alone would
    // overrun the budget again.
    if (left < kMinWhitenedSeconds) {
      search.MarkBudgetExhausted();
      return Status::Ok();
    }
    PM_ASSIGN_OR_RETURN(std::optional<Hypothesis> whitened,
                        search.WhitenedGlobal(std::max(0.5, left)));
    if (whitened) consider(*whitened);
    return Status::Ok();
  };
  // A stretched whole copy: its affine normal form before the global search
  // (which looks for similarities only).
  if (best && looks_stretched() && search.WholeCopySize()) PM_RETURN_IF_ERROR(try_whitened());
  progress.Report("registration", 0.3);
  if (!best || best->overlap < options.global_overlap) {
    PM_ASSIGN_OR_RETURN(std::optional<Hypothesis> global, search.Global());
    if (global) consider(*global);
  }
  progress.Report("registration", 0.6);
  if (!best) {
    return FailedPrecondition("no registration hypothesis: " + search.note());
  }
  if (best->method.find("affine") == std::string::npos) {
    PM_ASSIGN_OR_RETURN(Hypothesis refined, search.Refine(*best));
    best = refined;
  }
  if (looks_stretched()) {
    if (best->method.find("affine") == std::string::npos) {
      PM_ASSIGN_OR_RETURN(std::optional<Hypothesis> affine,
                          search.AffineFrom(*best, affine_name(*best)));
      if (affine) consider(*affine);
    }
    if (looks_stretched() && !whitened_tried) PM_RETURN_IF_ERROR(try_whitened());
  }
  return *best;
}

}  // namespace

Result<RegistrationResult> Register(const Eigen::MatrixX3d& original,
                                    const Eigen::MatrixX3d& suspect,
                                    const std::vector<Correspondence>& correspondences,
                                    const RegistrationOptions& options, const Progress& progress) {
  PM_RETURN_IF_ERROR(ValidateOptions(options));
  const Eigen::Index min_points = options.mode == RegistrationMode::kNone ? 1 : 4;
  if (original.rows() < min_points || suspect.rows() < min_points) {
    return InvalidArgument("registration needs at least " + std::to_string(min_points) +
                           " points in each cloud, got " + std::to_string(original.rows()) +
                           " original and " + std::to_string(suspect.rows()) + " suspect");
  }
  if (!suspect.allFinite()) return InvalidArgument("suspect has a non-finite coordinate");
  const bool affine = options.mode == RegistrationMode::kAffine ||
                      (options.mode == RegistrationMode::kAuto && !correspondences.empty());
  if (affine && correspondences.size() < 4) {
    return InvalidArgument("affine registration needs at least 4 correspondences, got " +
                           std::to_string(correspondences.size()));
  }
  Result<KdTree> built = KdTree::Build(original);
  if (!built.ok()) return built.status().WithContext("original");
  const KdTree& tree = *built;
  progress.Report("registration", 0);

  RegistrationResult result;
  result.original_spacing = MedianSpacing(tree);
  const Eigen::MatrixX3d sample = StrideSample(suspect, options.max_icp_points);
  IcpOptions icp;
  icp.model = options.allow_scale ? IcpModel::kSimilarity : IcpModel::kRigid;
  icp.iterations = options.icp_iterations;
  icp.trim_fraction = options.trim_fraction;
  icp.max_scale_change = options.max_scale_change;
  const double radius = options.overlap_spacing * result.original_spacing;

  AffineTransform initial;
  bool refine = options.mode != RegistrationMode::kNone && options.icp_iterations > 0;
  if (options.mode == RegistrationMode::kNone) {
    result.method = "none";
  } else if (affine) {
    PM_ASSIGN_OR_RETURN(initial, FitAffine(correspondences));
    icp.model = IcpModel::kAffine;
    result.method = options.icp_iterations > 0 ? "affine+icp" : "affine";
  } else if (options.mode == RegistrationMode::kIcp) {
    result.method = "icp";
  } else if (options.mode == RegistrationMode::kPca) {
    HypothesisSearch search(original, tree, suspect, options, result.original_spacing, progress);
    PM_ASSIGN_OR_RETURN(Hypothesis pca, search.Pca());
    initial = pca.transform;
    result.method = pca.method;
  } else {
    // kAuto without correspondences, or kGlobal. An untransformed copy is
    // accepted at once; otherwise the identity is the first incumbent.
    HypothesisSearch search(original, tree, suspect, options, result.original_spacing, progress);
    std::optional<Hypothesis> identity;
    const bool hint_only = options.pose_hint.has_value();
    if (hint_only) {
      PM_ASSIGN_OR_RETURN(Hypothesis hint,
                          search.Refine(Hypothesis{*options.pose_hint, "hint+icp"}));
      initial = hint.transform;
      result.method = hint.method;
      refine = false;
    } else if (options.mode == RegistrationMode::kAuto) {
      IcpOptions quick = icp;
      quick.iterations = options.candidate_iterations;
      PM_ASSIGN_OR_RETURN(Candidate screened, BestCandidate(tree, search.screen(),
                                                            {AffineTransform()}, quick, progress));
      initial = screened.transform;
      result.method = "icp";
      const double accept = std::max(options.identity_accept_spacing * result.original_spacing,
                                     options.identity_accept_distance);
      if (!(screened.score <= accept)) {
        PM_ASSIGN_OR_RETURN(IcpResult full,
                            RefineByIcp(tree, sample, AffineTransform(), icp, progress));
        identity = search.MeasureOnSample(full.transform, "icp");
      }
    }
    if (!hint_only && (options.mode == RegistrationMode::kGlobal || identity)) {
      PM_ASSIGN_OR_RETURN(Hypothesis found, SearchHypotheses(search, options, progress));
      if (identity && !Better(found, *identity, options)) found = *identity;
      initial = found.transform;
      result.method = found.method;
      refine = false;  // every hypothesis above is refined already
    }
    result.budget_exhausted = search.budget_exhausted();
    result.note = search.note();
  }
  progress.Report("registration", 0.9);

  result.suspect_to_original = initial;
  if (refine) {
    PM_ASSIGN_OR_RETURN(IcpResult refined, RefineByIcp(tree, sample, initial, icp, progress));
    result.suspect_to_original = refined.transform;
  }
  const Eigen::VectorXd d2 = NearestDistances2(tree, result.suspect_to_original.Apply(sample));
  result.overlap =
      static_cast<double>((d2.array() <= radius * radius).count()) / static_cast<double>(d2.size());
  // Over the overlapping share when it is smaller: clutter is not residual.
  result.rms = TrimmedRms(d2, std::clamp(result.overlap, 0.05, options.trim_fraction));
  if (result.overlap >= 0.5) result.note.clear();
  progress.Report("registration", 1);
  return result;
}

}  // namespace pointmark
