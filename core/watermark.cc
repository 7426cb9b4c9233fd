#include "core/watermark.h"

#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

#include "base/parallel.h"
#include "core/extract/detection.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/knn_graph.h"
#include "core/geometry/mls.h"
#include "core/patching.h"
#include "core/spectral/eigen_solver.h"

namespace pointmark {
namespace {

std::string Str(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

Eigen::MatrixX3d Gather(const Eigen::MatrixX3d& all, const std::vector<int32_t>& idx) {
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(idx.size()), 3);
  for (size_t i = 0; i < idx.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = all.row(idx[i]);
  return out;
}

Sha256Digest PositionsDigest(const Eigen::MatrixX3d& p) {
  // Column-major doubles as stored (x column, then y, then z), little-endian hosts.
  return Sha256(std::string_view(reinterpret_cast<const char*>(p.data()),
                                 static_cast<size_t>(p.size()) * sizeof(double)));
}

int PatchEigenvectorCount(size_t points, const WatermarkParams& params) {
  return static_cast<int>(points / static_cast<size_t>(params.freq_usage));
}

// Eigenvectors of one patch's kNN Laplacian (steps 2-3), rounded to float32:
// embedding uses the rounded basis too, so Verify's stored copy is exact.
Result<PatchBasis> BasisOfPatch(const Eigen::MatrixX3d& points, const WatermarkParams& params) {
  const int a = static_cast<int>(points.rows());
  const int m = PatchEigenvectorCount(points.rows(), params);
  PM_ASSIGN_OR_RETURN(Eigen::SparseMatrix<double> laplacian,
                      BuildKnnLaplacian(points, params.neighbors));
  const int null_dim = params.skip_null_space ? CountConnectedComponents(laplacian) : 0;
  if (m + null_dim >= a) {
    return InvalidArgument("patch of " + std::to_string(a) + " points has " +
                           std::to_string(null_dim) + " graph components: cannot use " +
                           std::to_string(m) + " eigenvectors above them");
  }
  PM_ASSIGN_OR_RETURN(EigenPairs pairs, SmallestEigenpairs(laplacian, m + null_dim));
  PatchBasis basis;
  basis.null_dimension = null_dim;
  basis.eigenvalues = pairs.values.tail(m);
  basis.vectors = pairs.vectors.rightCols(m).cast<float>();
  return basis;
}

// Patch indices by decreasing size, ties by index.
std::vector<size_t> LargestFirst(const std::vector<std::vector<int32_t>>& patches) {
  std::vector<size_t> order(patches.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return patches[a].size() > patches[b].size(); });
  return order;
}

// V^T x for a float32 basis V, in double precision as with a double copy of
// V, but converting a few columns at a time: a whole copy is a fresh
// 8am-byte allocation per patch, whose page faults cost more than the
// product. (The bunny's and the parasaurolophus's verify reports came out
// bit-identical to those computed with the whole copy.)
Eigen::VectorXd ProjectOnBasis(const Eigen::MatrixXf& v, const Eigen::VectorXd& x) {
  constexpr Eigen::Index kBlock = 16;
  Eigen::VectorXd out(v.cols());
  Eigen::MatrixXd block(v.rows(), std::min(kBlock, v.cols()));
  for (Eigen::Index j = 0; j < v.cols(); j += kBlock) {
    const Eigen::Index w = std::min(kBlock, v.cols() - j);
    block.leftCols(w) = v.middleCols(j, w).cast<double>();
    out.segment(j, w).noalias() = block.leftCols(w).transpose() * x;
  }
  return out;
}

// b_j = p_j * (2 M_j - 1) with M_j = W_{(j mod w)} (steps 6-7).
Eigen::VectorXd ChipValues(const std::vector<int8_t>& signs, const std::vector<uint8_t>& bits) {
  Eigen::VectorXd b(static_cast<Eigen::Index>(signs.size()));
  for (size_t j = 0; j < signs.size(); ++j) b(j) = signs[j] * (bits[j % bits.size()] ? 1.0 : -1.0);
  return b;
}

// Steps 4, 8 and 9 on one signal (coordinates or colors), exactly as the
// paper writes them: Z = V^T P, R = P - V Z, Z' = Z + amplitude * b, P' = R + V Z'.
Eigen::MatrixX3d Modulate(const Eigen::MatrixX3d& signal, const Eigen::MatrixXd& v,
                          const Eigen::VectorXd& b, double amplitude) {
  const Eigen::MatrixXd z = v.transpose() * signal;  // m x 3
  const Eigen::MatrixX3d r = signal - v * z;
  Eigen::MatrixXd z_marked = z;
  z_marked.colwise() += amplitude * b;
  return r + v * z_marked;
}

double ColorRange(const PointCloud& cloud) { return cloud.colors.maxCoeff() > 1.0 ? 255.0 : 1.0; }

Status CheckRecord(const PointCloud& original, const EmbedRecord& record) {
  if (original.size() != record.point_count) {
    return InvalidArgument("original has " + std::to_string(original.size()) +
                           " points, the record expects " + std::to_string(record.point_count));
  }
  if (PositionsDigest(original.positions) != record.original_digest) {
    return InvalidArgument("original does not match the record: SHA-256 of its positions differs");
  }
  PM_RETURN_IF_ERROR(record.params.Validate().WithContext("record parameters"));
  for (size_t k = 0; k < record.patches.size(); ++k) {
    for (int32_t i : record.patches[k]) {
      if (i < 0 || i >= record.point_count) {
        return InvalidArgument("record patch " + std::to_string(k) + " names point " +
                               std::to_string(i) + " of " + std::to_string(record.point_count));
      }
    }
  }
  if (!record.bases.empty() && record.bases.size() != record.patches.size()) {
    return InvalidArgument("record has " + std::to_string(record.bases.size()) + " bases for " +
                           std::to_string(record.patches.size()) + " patches");
  }
  return Status::Ok();
}

Status CheckBasisShape(const PatchBasis& basis, size_t patch, size_t points,
                       const WatermarkParams& params) {
  const int m = PatchEigenvectorCount(points, params);
  if (basis.vectors.rows() != static_cast<Eigen::Index>(points) || basis.vectors.cols() != m ||
      basis.eigenvalues.size() != m) {
    return DataLoss("basis of patch " + std::to_string(patch) + " is " +
                    std::to_string(basis.vectors.rows()) + " x " +
                    std::to_string(basis.vectors.cols()) + ", expected " + std::to_string(points) +
                    " x " + std::to_string(m));
  }
  return Status::Ok();
}

}  // namespace

Status WatermarkParams::Validate() const {
  if (bits < 1 || bits > 160)
    return InvalidArgument("bits must be in 1..160, got " + std::to_string(bits));
  if (chip_rate < 1)
    return InvalidArgument("chip rate must be >= 1, got " + std::to_string(chip_rate));
  if (freq_usage < 1)
    return InvalidArgument("frequency usage u must be >= 1, got " + std::to_string(freq_usage));
  if (!(strength >= 0 && strength <= 0.1))
    return InvalidArgument("strength must be in [0, 0.1], got " + Str(strength));
  if (!(color_strength >= 0 && color_strength <= 0.5)) {
    return InvalidArgument("color strength must be in [0, 0.5], got " + Str(color_strength));
  }
  if (neighbors < 6 || neighbors > 12) {
    return InvalidArgument("neighbors k must be in 6..12 (the paper's range), got " +
                           std::to_string(neighbors));
  }
  if (patch_size != 0 && patch_size < min_patch_points()) {
    return InvalidArgument("patch size " + std::to_string(patch_size) + " is below u*c*w = " +
                           std::to_string(freq_usage) + "*" + std::to_string(chip_rate) + "*" +
                           std::to_string(bits) + " = " + std::to_string(min_patch_points()));
  }
  return Status::Ok();
}

Result<EmbedResult> Embed(const PointCloud& original, const SecretKey& key,
                          const WatermarkParams& params, const EmbedOptions& options,
                          const Progress& progress) {
  PM_RETURN_IF_ERROR(params.Validate());
  if (key.empty()) return InvalidArgument("secret key is empty");
  const int64_t n = original.size();
  if (n < params.min_patch_points()) {
    return InvalidArgument(
        "cloud has " + std::to_string(n) +
        " points, parameters need at least u*c*w = " + std::to_string(params.min_patch_points()));
  }
  if (!original.positions.allFinite()) return InvalidArgument("cloud has non-finite coordinates");
  const bool colors = params.colors;
  if (colors && !original.has_colors())
    return InvalidArgument("color embedding asked for a cloud without colors");

  EmbedResult result;
  EmbedRecord& record = result.record;
  record.params = params;
  record.point_count = n;
  record.frame = ComputePcaFrame(original.positions);
  record.watermark_hash = WatermarkHash(key, record.frame);
  record.diagonal = ComputeBoundingBox(original.positions).Diagonal();
  record.original_digest = PositionsDigest(original.positions);
  if (!(record.diagonal > 0)) return InvalidArgument("cloud has a zero-size bounding box");

  progress.Report("patching", 0);
  const int target = params.patch_size > 0 ? params.patch_size : params.min_patch_points();
  PM_ASSIGN_OR_RETURN(record.patches, BuildPatches(original.positions, target));
  progress.Report("patching", 1);

  const std::vector<uint8_t> bits = WatermarkBits(record.watermark_hash, params.bits);
  const double amplitude = params.strength * record.diagonal;
  const double color_amplitude = colors ? params.color_strength * ColorRange(original) : 0;
  result.marked = original;
  if (!options.basis_sink) record.bases.resize(record.patches.size());

  if (options.layout_sink) PM_RETURN_IF_ERROR(options.layout_sink(record));

  // Largest patches first: the eigen solve grows faster than linearly with
  // the patch size, and a big patch handed out last keeps one worker busy
  // while the others idle. Each patch's result does not depend on the order.
  const std::vector<size_t> order = LargestFirst(record.patches);
  std::mutex progress_mu;
  size_t done = 0;
  Status status = ParallelFor(
      record.patches.size(), options.threads,
      [&](size_t nth) -> Status {
        const size_t k = order[nth];
        const auto& idx = record.patches[k];
        const Eigen::MatrixX3d points = Gather(original.positions, idx);
        PM_ASSIGN_OR_RETURN(PatchBasis basis, BasisOfPatch(points, params));
        const Eigen::MatrixXd v = basis.vectors.cast<double>();
        const Eigen::VectorXd b = ChipValues(
            ChipSigns(record.watermark_hash, params.prng, k, static_cast<int>(v.cols())), bits);
        const Eigen::MatrixX3d marked = Modulate(points, v, b, amplitude);
        for (size_t i = 0; i < idx.size(); ++i)
          result.marked.positions.row(idx[i]) = marked.row(static_cast<Eigen::Index>(i));
        if (colors) {
          const Eigen::MatrixX3d marked_colors =
              Modulate(Gather(original.colors, idx), v, b, color_amplitude);
          for (size_t i = 0; i < idx.size(); ++i)
            result.marked.colors.row(idx[i]) = marked_colors.row(static_cast<Eigen::Index>(i));
        }
        if (options.basis_sink) {
          PM_RETURN_IF_ERROR(options.basis_sink(k, std::move(basis)));
        } else {
          record.bases[k] = std::move(basis);
        }
        std::lock_guard<std::mutex> lock(progress_mu);
        progress.Report("eigen",
                        static_cast<double>(++done) / static_cast<double>(record.patches.size()));
        return Status::Ok();
      },
      progress);
  PM_RETURN_IF_ERROR(status);

  const Eigen::VectorXd displacement =
      (result.marked.positions - original.positions).rowwise().norm();
  Distortion& d = result.distortion;
  d.rms = std::sqrt(displacement.squaredNorm() / static_cast<double>(n));
  d.max = displacement.maxCoeff();
  d.rms_fraction = d.rms / record.diagonal;
  d.max_fraction = d.max / record.diagonal;
  if (colors) {
    d.color_rms = std::sqrt((result.marked.colors - original.colors).squaredNorm() /
                            static_cast<double>(3 * n));
  }
  record.marked_digest = PositionsDigest(result.marked.positions);
  return result;
}

Result<PatchBasis> ComputePatchBasis(const PointCloud& original, const EmbedRecord& record,
                                     size_t patch) {
  if (patch >= record.patches.size()) {
    return InvalidArgument("patch " + std::to_string(patch) + " of " +
                           std::to_string(record.patches.size()));
  }
  PM_RETURN_IF_ERROR(CheckRecord(original, record));
  return BasisOfPatch(Gather(original.positions, record.patches[patch]), record.params);
}

Result<VerifyReport> Verify(const PointCloud& original, const EmbedRecord& record,
                            const SecretKey& key, const PointCloud& suspect,
                            const VerifyOptions& options, const Progress& progress) {
  PM_RETURN_IF_ERROR(CheckRecord(original, record));
  if (key.empty()) return InvalidArgument("secret key is empty");
  if (suspect.size() == 0) return InvalidArgument("suspect cloud is empty");
  if (!suspect.positions.allFinite()) return InvalidArgument("suspect has non-finite coordinates");
  if (!(options.p_threshold > 0 && options.p_threshold < 1)) {
    return InvalidArgument("p-value threshold must be in (0, 1), got " + Str(options.p_threshold));
  }
  const WatermarkParams& params = record.params;
  const Sha1Digest hash = WatermarkHash(key, record.frame);
  const std::vector<uint8_t> bits = WatermarkBits(hash, params.bits);

  VerifyReport report;
  progress.Report("registration", 0);
  RegistrationOptions reg_options;
  reg_options.mode = options.registration;
  PM_ASSIGN_OR_RETURN(RegistrationResult reg,
                      Register(original.positions, suspect.positions, options.correspondences,
                               reg_options, progress));
  report.registration = reg.method;
  report.registration_linear = reg.suspect_to_original.linear;
  report.registration_translation = reg.suspect_to_original.translation;
  report.registration_rms = reg.rms;
  progress.Report("registration", 1);

  progress.Report("mls", 0);
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(reg.suspect_to_original.Apply(suspect.positions)));
  MlsOptions mls_options;
  mls_options.threads = options.threads;
  // Registration measured the original's spacing on the same points.
  mls_options.query_spacing = reg.original_spacing;
  PM_ASSIGN_OR_RETURN(MlsProjection projection,
                      ProjectOntoSurface(original.positions, tree, mls_options, progress));
  progress.Report("mls", 1);

  // Displacement per original point, summed over x, y, z (step 4's s_j is
  // the sum of the three coordinate differences); masked points count as unchanged.
  const int64_t n = original.size();
  Eigen::VectorXd geometry_signal(n);
  for (int64_t i = 0; i < n; ++i) {
    geometry_signal(i) =
        projection.covered[i] ? (projection.points.row(i) - original.positions.row(i)).sum() : 0.0;
  }
  Eigen::VectorXd color_signal;
  report.colors_checked = params.colors && original.has_colors() && suspect.has_colors();
  if (report.colors_checked) {
    const Eigen::MatrixX3d colors =
        InterpolateAttributes(projection.points, tree, suspect.colors, 4);
    color_signal.resize(n);
    for (int64_t i = 0; i < n; ++i) {
      color_signal(i) =
          projection.covered[i] ? (colors.row(i) - original.colors.row(i)).sum() : 0.0;
    }
  }

  report.patches.resize(record.patches.size());
  std::mutex progress_mu;
  size_t done = 0;
  Status status = ParallelFor(
      record.patches.size(), options.threads,
      [&](size_t k) -> Status {
        const auto& idx = record.patches[k];
        PatchReport& pr = report.patches[k];
        pr.points = static_cast<int>(idx.size());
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
        Eigen::VectorXd s = project(geometry_signal);
        if (report.colors_checked) {
          // Geometry and color chips, each normalised, add into one matched filter.
          const Eigen::VectorXd sc = project(color_signal);
          const double ng = s.norm(), nc = sc.norm();
          s = (ng > 0 ? s / ng : s) + (nc > 0 ? sc / nc : sc);
        }
        const std::vector<int8_t> signs =
            ChipSigns(hash, params.prng, k, static_cast<int>(v.cols()));
        const PatchStatistics st =
            ComputePatchStatistics(std::vector<double>(s.data(), s.data() + s.size()), signs, bits);
        pr.correlation = st.correlation;
        pr.erasures = st.erasures;
        pr.z_score = st.z;
        pr.p_value = NormalUpperTail(st.z);
        std::lock_guard<std::mutex> lock(progress_mu);
        progress.Report("detect",
                        static_cast<double>(++done) / static_cast<double>(record.patches.size()));
        return Status::Ok();
      },
      progress);
  PM_RETURN_IF_ERROR(status);

  std::vector<double> scores;
  for (const PatchReport& pr : report.patches) {
    if (pr.missing) continue;
    scores.push_back(pr.z_score);
    report.c_hat = std::max(report.c_hat, pr.correlation);
  }
  report.patches_tested = static_cast<int>(scores.size());
  const CombinedDecision decision = CombinePatchScores(scores);
  report.p_value = decision.p_value;
  report.log10_p_value = decision.log10_p_value;
  report.p_value_bound = decision.p_value_bound;
  report.combined_z = decision.combined_z;
  report.present = report.p_value <= options.p_threshold;
  report.paper_rule_present = report.c_hat > options.paper_threshold;
  return report;
}

}  // namespace pointmark
