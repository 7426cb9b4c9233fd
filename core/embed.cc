// Embed (docs/method.md "Embedding" 1-11) and what it shares with Verify:
// parameter validation, the positions digest, the record check.
#include <algorithm>
#include <cmath>
#include <mutex>
#include <string>

#include "base/parallel.h"
#include "core/modulation.h"
#include "core/patch_basis.h"
#include "core/patching.h"
#include "core/watermark.h"

namespace pointmark {
namespace {

// Patch indices by decreasing size, ties by index.
std::vector<size_t> LargestFirst(const std::vector<std::vector<int32_t>>& patches) {
  std::vector<size_t> order(patches.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return patches[a].size() > patches[b].size(); });
  return order;
}

double ColorRange(const PointCloud& cloud) { return cloud.colors.maxCoeff() > 1.0 ? 255.0 : 1.0; }

}  // namespace

Sha256Digest PositionsDigest(const Eigen::MatrixX3d& p) {
  return Sha256(std::string_view(reinterpret_cast<const char*>(p.data()),
                                 static_cast<size_t>(p.size()) * sizeof(double)));
}

namespace {

// A given layout: every point at most once, indices increasing within a patch.
Status CheckLayout(const std::vector<std::vector<int32_t>>& layout, int64_t points) {
  if (layout.empty()) return InvalidArgument("the given patch layout has no patches");
  std::vector<uint8_t> seen(static_cast<size_t>(points), 0);
  for (size_t k = 0; k < layout.size(); ++k) {
    int64_t last = -1;
    for (int32_t i : layout[k]) {
      if (i <= last || i >= points || seen[static_cast<size_t>(i)]) {
        return InvalidArgument("the given patch layout is not one of this cloud: patch " +
                               std::to_string(k) + " names point " + std::to_string(i) + " of " +
                               std::to_string(points) + " out of order, out of range or again");
      }
      seen[static_cast<size_t>(i)] = 1;
      last = i;
    }
  }
  return Status::Ok();
}

}  // namespace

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

Status WatermarkParams::Validate() const {
  if (bits < 1 || bits > 160)
    return InvalidArgument("bits must be in 1..160, got " + std::to_string(bits));
  // Bounded so that u*c*w stays far inside an int (a record or a request may
  // carry any value).
  if (chip_rate < 1 || chip_rate > kMaxChipRate) {
    return InvalidArgument("chip rate must be in 1.." + std::to_string(kMaxChipRate) + ", got " +
                           std::to_string(chip_rate));
  }
  if (freq_usage < 1 || freq_usage > kMaxFreqUsage) {
    return InvalidArgument("frequency usage u must be in 1.." + std::to_string(kMaxFreqUsage) +
                           ", got " + std::to_string(freq_usage));
  }
  if (!(strength >= 0 && strength <= 0.1))
    return InvalidArgument("strength must be in [0, 0.1], got " + FormatNumber(strength));
  if (!(color_strength >= 0 && color_strength <= 0.5)) {
    return InvalidArgument("color strength must be in [0, 0.5], got " +
                           FormatNumber(color_strength));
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
  // A patch holds fewer than 2S points and m = floor(a/u) eigenvectors, so its
  // basis takes under (2S)^2/u floats: bound it before anything is solved.
  const int64_t target = patch_size > 0 ? patch_size : min_patch_points();
  const int64_t max_points = 2 * target - 1;
  // In double: a patch size near INT_MAX overflows the product in int64.
  const double basis_bytes = static_cast<double>(max_points) *
                             static_cast<double>(max_points / freq_usage) * sizeof(float);
  if (basis_bytes > static_cast<double>(kMaxBasisBytes)) {
    return InvalidArgument(
        "patch size " + std::to_string(target) + " with u = " + std::to_string(freq_usage) +
        " allows a patch basis of " + FormatNumber(std::round(basis_bytes / 104857.6) / 10) +
        " MiB (up to 2S points x 2S/u " + "eigenvectors), more than the limit of " +
        std::to_string(kMaxBasisBytes >> 20) + " MiB");
  }
  return Status::Ok();
}

bool WatermarkParams::SamePatchingAs(const WatermarkParams& other) const {
  const auto target = [](const WatermarkParams& p) {
    return p.patch_size > 0 ? p.patch_size : p.min_patch_points();
  };
  return bits == other.bits && chip_rate == other.chip_rate && freq_usage == other.freq_usage &&
         target(*this) == target(other) && neighbors == other.neighbors &&
         skip_null_space == other.skip_null_space;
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
  if (!options.paper_hash) record.copy_nonce = options.copy_nonce.value_or(RandomCopyNonce());
  record.watermark_hash = WatermarkHash(key, record.frame, record.copy_nonce);
  record.diagonal = ComputeBoundingBox(original.positions).Diagonal();
  record.original_digest = PositionsDigest(original.positions);
  if (!(record.diagonal > 0)) return InvalidArgument("cloud has a zero-size bounding box");

  progress.Report("patching", 0);
  const int target = params.patch_size > 0 ? params.patch_size : params.min_patch_points();
  if (options.layout != nullptr) {
    PM_RETURN_IF_ERROR(CheckLayout(*options.layout, n));
    record.patches = *options.layout;
  } else {
    PM_ASSIGN_OR_RETURN(record.patches, BuildPatches(original.positions, target));
  }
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
        PatchBasis basis;
        if (options.basis_source) {
          PM_ASSIGN_OR_RETURN(basis, options.basis_source(k));
          PM_RETURN_IF_ERROR(CheckBasisShape(basis, k, idx.size(), params));
        } else {
          PM_ASSIGN_OR_RETURN(basis, BasisOfPatch(points, params));
        }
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

Result<CheckedRecord> CheckedRecord::Create(const PointCloud* original, const EmbedRecord* record) {
  PM_RETURN_IF_ERROR(CheckRecord(*original, *record));
  return CheckedRecord(original, record);
}

Result<PatchBasis> ComputePatchBasis(const CheckedRecord& checked, size_t patch) {
  const EmbedRecord& record = checked.record();
  if (patch >= record.patches.size()) {
    return InvalidArgument("patch " + std::to_string(patch) + " of " +
                           std::to_string(record.patches.size()));
  }
  return BasisOfPatch(Gather(checked.original().positions, record.patches[patch]), record.params);
}

Result<PatchBasis> ComputePatchBasis(const PointCloud& original, const EmbedRecord& record,
                                     size_t patch) {
  PM_ASSIGN_OR_RETURN(CheckedRecord checked, CheckedRecord::Create(&original, &record));
  return ComputePatchBasis(checked, patch);
}

}  // namespace pointmark
