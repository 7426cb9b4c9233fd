#include "core/extract/registration.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <string>

#include "core/extract/icp.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"

namespace pointmark {
namespace {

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
  if (!(o.identity_accept_spacing >= 0) || !(o.overlap_spacing > 0)) {
    return InvalidArgument("identity_accept_spacing must be >= 0 and overlap_spacing > 0");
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

}  // namespace

std::string_view RegistrationModeName(RegistrationMode mode) {
  switch (mode) {
    case RegistrationMode::kAuto:
      return "auto";
    case RegistrationMode::kPca:
      return "pca";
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
       {RegistrationMode::kAuto, RegistrationMode::kPca, RegistrationMode::kIcp,
        RegistrationMode::kAffine, RegistrationMode::kNone}) {
    if (name == RegistrationModeName(mode)) return mode;
  }
  return InvalidArgument("unknown registration '" + std::string(name) +
                         "': expected auto, pca, icp, affine or none");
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
        return InvalidArgument("line " + std::to_string(line_number) + ": '" + std::string(token) +
                               "' is not a number");
      }
      if (!std::isfinite(value)) {
        return InvalidArgument("line " + std::to_string(line_number) + ": '" + std::string(token) +
                               "' is not finite");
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

  AffineTransform initial;
  if (options.mode == RegistrationMode::kNone) {
    result.method = "none";
  } else if (affine) {
    PM_ASSIGN_OR_RETURN(initial, FitAffine(correspondences));
    icp.model = IcpModel::kAffine;
    result.method = options.icp_iterations > 0 ? "affine+icp" : "affine";
  } else if (options.mode == RegistrationMode::kIcp) {
    result.method = "icp";
  } else {
    // kPca, or kAuto without correspondences: screen candidates cheaply.
    const Eigen::MatrixX3d screen = StrideSample(suspect, options.max_candidate_points);
    IcpOptions quick = icp;
    quick.iterations = options.candidate_iterations;
    Candidate best;
    result.method = "pca+icp";
    if (options.mode == RegistrationMode::kAuto) {
      PM_ASSIGN_OR_RETURN(best, BestCandidate(tree, screen, {AffineTransform()}, quick, progress));
      result.method = "icp";
    }
    progress.Report("registration", 0.2);
    if (!(best.score <= options.identity_accept_spacing * result.original_spacing)) {
      PM_ASSIGN_OR_RETURN(
          Candidate pca,
          BestCandidate(tree, screen, PcaCandidates(original, suspect, options.allow_scale), quick,
                        progress));
      if (pca.score < best.score) {
        best = pca;
        result.method = "pca+icp";
      }
    }
    initial = best.transform;
  }
  progress.Report("registration", 0.6);

  result.suspect_to_original = initial;
  if (options.mode != RegistrationMode::kNone && options.icp_iterations > 0) {
    PM_ASSIGN_OR_RETURN(IcpResult refined, RefineByIcp(tree, sample, initial, icp, progress));
    result.suspect_to_original = refined.transform;
  }
  const Eigen::VectorXd d2 = NearestDistances2(tree, result.suspect_to_original.Apply(sample));
  result.rms = TrimmedRms(d2, options.trim_fraction);
  const double overlap_radius = options.overlap_spacing * result.original_spacing;
  result.overlap = static_cast<double>((d2.array() <= overlap_radius * overlap_radius).count()) /
                   static_cast<double>(d2.size());
  progress.Report("registration", 1);
  return result;
}

}  // namespace pointmark
