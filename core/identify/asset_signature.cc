#include "core/identify/asset_signature.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "base/crc32.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/normals.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"
#include "core/identify/describe.h"

namespace pointmark {

static_assert(std::endian::native == std::endian::little,
              "the signature format is little-endian and written with memcpy");

namespace {

constexpr char kMagic[8] = {'P', 'M', 'S', 'I', 'G', 'N', 'A', 'T'};
// Everything but the per-descriptor arrays: magic, version, total length,
// level, normal_neighbors, radius, spacing, voxel, diagonal, point_count,
// downsampled_points, descriptor count, centroid, and the CRC-32 trailer.
constexpr size_t kFixedBytes = 8 + 4 + 8 + 4 + 4 + 8 * 4 + 8 + 4 + 4 + 3 * 8 + 4;
constexpr size_t kRowBytes = sizeof(float) * (3 + kFpfhBins);
// More descriptors than this is not a signature this code wrote (and would
// be an allocation an attacker chose).
constexpr uint32_t kMaxRows = 1u << 20;

class Writer {
 public:
  explicit Writer(size_t bytes) { out_.reserve(bytes); }
  template <typename T>
  void Put(T v) {
    static_assert(std::is_arithmetic_v<T>);
    PutBytes(&v, sizeof v);
  }
  void PutBytes(const void* p, size_t n) {
    if (n > 0) out_.append(static_cast<const char*>(p), n);
  }
  std::string Finish() {
    Put<uint32_t>(Crc32(out_));
    return std::move(out_);
  }

 private:
  std::string out_;
};

// Reads fixed-width fields; every read is bounds-checked (kDataLoss).
class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  template <typename T>
  Status Get(T* v, std::string_view field) {
    return GetBytes(v, sizeof(T), field);
  }
  Status GetBytes(void* p, size_t n, std::string_view field) {
    if (n > data_.size() - pos_) {
      return DataLoss("signature truncated in " + std::string(field) + " at byte " +
                      std::to_string(pos_));
    }
    if (n > 0) std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
    return Status::Ok();
  }
  size_t left() const { return data_.size() - pos_; }

 private:
  std::string_view data_;
  size_t pos_ = 0;
};

}  // namespace

double LevelRatio(int level) { return std::exp2(0.5 * level); }

Status SignatureOptions::Validate() const {
  if (!(voxel_fraction > 0 && voxel_fraction < 1)) {
    return InvalidArgument("voxel_fraction must be in (0, 1), got " + FormatNumber(voxel_fraction));
  }
  if (normal_neighbors < 3) {
    return InvalidArgument("normal_neighbors must be >= 3, got " +
                           std::to_string(normal_neighbors));
  }
  if (!(feature_radius_voxels > 0 && std::isfinite(feature_radius_voxels))) {
    return InvalidArgument("feature_radius_voxels must be > 0, got " +
                           FormatNumber(feature_radius_voxels));
  }
  if (max_descriptors < 1 || static_cast<uint32_t>(max_descriptors) > kMaxRows) {
    return InvalidArgument("max_descriptors must be in [1, " + std::to_string(kMaxRows) +
                           "], got " + std::to_string(max_descriptors));
  }
  if (min_points < 3) {
    return InvalidArgument("min_points must be >= 3, got " + std::to_string(min_points));
  }
  return Status::Ok();
}

Status AssetSignature::Validate() const {
  const auto positive = [](double v) { return v > 0 && std::isfinite(v); };
  if (level < 0 || level > kMaxSignatureLevel) {
    return InvalidArgument("signature level " + std::to_string(level) + " is outside [0, " +
                           std::to_string(kMaxSignatureLevel) + "]");
  }
  if (normal_neighbors < 3) {
    return InvalidArgument("signature normal_neighbors must be >= 3, got " +
                           std::to_string(normal_neighbors));
  }
  if (!positive(feature_radius_voxels)) {
    return InvalidArgument("signature feature_radius_voxels must be > 0");
  }
  if (!positive(spacing) || !positive(voxel) || !positive(diagonal)) {
    return InvalidArgument("signature spacing, voxel and diagonal must be finite and > 0, got " +
                           FormatNumber(spacing) + ", " + FormatNumber(voxel) + ", " +
                           FormatNumber(diagonal));
  }
  // The voxel must be the level's: Rank describes suspects at the levels alone.
  if (std::abs(voxel / (spacing * LevelRatio(level)) - 1) > 1e-6) {
    return InvalidArgument("signature voxel " + FormatNumber(voxel) + " is not spacing " +
                           FormatNumber(spacing) + " times the ratio of level " +
                           std::to_string(level));
  }
  if (point_count < 1 || downsampled_points < 1) {
    return InvalidArgument("signature point counts must be >= 1");
  }
  if (!centroid.allFinite()) return InvalidArgument("signature centroid is not finite");
  if (descriptors.rows() < 1 || positions.rows() != descriptors.rows()) {
    return InvalidArgument("signature has " + std::to_string(descriptors.rows()) +
                           " descriptors and " + std::to_string(positions.rows()) +
                           " positions, needs the same number >= 1");
  }
  if (static_cast<uint64_t>(descriptors.rows()) > kMaxRows) {
    return InvalidArgument("signature has " + std::to_string(descriptors.rows()) +
                           " descriptors, at most " + std::to_string(kMaxRows));
  }
  if (!positions.allFinite()) return InvalidArgument("signature positions are not finite");
  if (!descriptors.allFinite() || descriptors.minCoeff() < 0) {
    return InvalidArgument("signature descriptors must be finite and >= 0");
  }
  return Status::Ok();
}

Result<AssetSignature> ComputeAssetSignature(const Eigen::MatrixX3d& points,
                                             const SignatureOptions& options) {
  PM_RETURN_IF_ERROR(options.Validate());
  PM_RETURN_IF_ERROR(CheckDescribable(points, "asset"));
  AssetSignature s;
  s.normal_neighbors = options.normal_neighbors;
  s.feature_radius_voxels = options.feature_radius_voxels;
  s.point_count = points.rows();
  s.diagonal = ComputeBoundingBox(points).Diagonal();
  s.centroid = points.colwise().mean().transpose();
  {
    PM_ASSIGN_OR_RETURN(KdTree full, KdTree::Build(points));
    s.spacing = MedianSpacing(full);
  }
  if (!(s.spacing > 0)) return FailedPrecondition("asset: most points are duplicates");
  // The level nearest (in log scale) to the target voxel.
  const double ratio = options.voxel_fraction * s.diagonal / s.spacing;
  s.level = std::clamp(static_cast<int>(std::lround(2 * std::log2(ratio))), 0, kMaxSignatureLevel);
  s.voxel = s.spacing * LevelRatio(s.level);

  DescribeOptions describe;
  describe.normal_neighbors = options.normal_neighbors;
  describe.feature_radius_voxels = options.feature_radius_voxels;
  describe.min_points = options.min_points;
  describe.threads = options.threads;
  PM_ASSIGN_OR_RETURN(Description d,
                      DescribeAtVoxel(points, s.voxel, describe, options.max_descriptors, "asset"));
  s.downsampled_points = static_cast<int32_t>(d.downsampled_points);
  s.positions = (d.positions.rowwise() - s.centroid.transpose()).cast<float>();
  s.descriptors = std::move(d.descriptors);
  return s;
}

Result<std::string> SerializeSignature(const AssetSignature& s) {
  PM_RETURN_IF_ERROR(s.Validate());
  const auto rows = static_cast<uint32_t>(s.descriptors.rows());
  const uint64_t total = kFixedBytes + uint64_t{rows} * kRowBytes;
  Writer w(total);
  w.PutBytes(kMagic, sizeof kMagic);
  w.Put<uint32_t>(kSignatureFormatVersion);
  w.Put<uint64_t>(total);
  w.Put<int32_t>(s.level);
  w.Put<int32_t>(s.normal_neighbors);
  w.Put<double>(s.feature_radius_voxels);
  w.Put<double>(s.spacing);
  w.Put<double>(s.voxel);
  w.Put<double>(s.diagonal);
  w.Put<int64_t>(s.point_count);
  w.Put<int32_t>(s.downsampled_points);
  w.Put<uint32_t>(rows);
  w.PutBytes(s.centroid.data(), 3 * sizeof(double));
  // Both matrices are row-major: rows of 3 and 33 floats, in order.
  w.PutBytes(s.positions.data(), sizeof(float) * 3 * rows);
  w.PutBytes(s.descriptors.data(), sizeof(float) * kFpfhBins * rows);
  return w.Finish();
}

Result<AssetSignature> ParseSignature(std::string_view bytes) {
  if (bytes.size() < kFixedBytes) {
    return DataLoss("signature is " + std::to_string(bytes.size()) +
                    " bytes, shorter than its fixed part (" + std::to_string(kFixedBytes) + ")");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    return InvalidArgument("signature does not start with its magic bytes PMSIGNAT");
  }
  Reader r(bytes.substr(sizeof kMagic));
  uint32_t version = 0;
  uint64_t total = 0;
  PM_RETURN_IF_ERROR(r.Get(&version, "version"));
  if (version != kSignatureFormatVersion) {
    return InvalidArgument("signature format version " + std::to_string(version) +
                           " is not supported (this build reads " +
                           std::to_string(kSignatureFormatVersion) + ")");
  }
  PM_RETURN_IF_ERROR(r.Get(&total, "length"));
  if (total != bytes.size()) {
    return DataLoss(total > bytes.size()
                        ? "signature truncated: its header says " + std::to_string(total) +
                              " bytes, got " + std::to_string(bytes.size())
                        : "signature has " + std::to_string(bytes.size() - total) +
                              " trailing bytes after the " + std::to_string(total) +
                              " its header says");
  }
  const std::string_view body = bytes.substr(0, bytes.size() - sizeof(uint32_t));
  uint32_t stored = 0;
  std::memcpy(&stored, bytes.data() + body.size(), sizeof stored);
  if (Crc32(body) != stored) {
    return DataLoss("signature checksum mismatch (CRC-32): the bytes are corrupt");
  }
  AssetSignature s;
  int32_t i32 = 0;
  uint32_t rows = 0;
  PM_RETURN_IF_ERROR(r.Get(&i32, "level"));
  s.level = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32, "normal_neighbors"));
  s.normal_neighbors = i32;
  PM_RETURN_IF_ERROR(r.Get(&s.feature_radius_voxels, "feature_radius_voxels"));
  PM_RETURN_IF_ERROR(r.Get(&s.spacing, "spacing"));
  PM_RETURN_IF_ERROR(r.Get(&s.voxel, "voxel"));
  PM_RETURN_IF_ERROR(r.Get(&s.diagonal, "diagonal"));
  PM_RETURN_IF_ERROR(r.Get(&s.point_count, "point_count"));
  PM_RETURN_IF_ERROR(r.Get(&s.downsampled_points, "downsampled_points"));
  PM_RETURN_IF_ERROR(r.Get(&rows, "descriptor count"));
  PM_RETURN_IF_ERROR(r.GetBytes(s.centroid.data(), 3 * sizeof(double), "centroid"));
  // The length was checked against the bytes: the count must fill it exactly.
  if (rows > kMaxRows || kFixedBytes + uint64_t{rows} * kRowBytes != total) {
    return DataLoss("signature descriptor count " + std::to_string(rows) + " does not match its " +
                    std::to_string(total) + " bytes");
  }
  s.positions.resize(rows, 3);
  s.descriptors.resize(rows, kFpfhBins);
  PM_RETURN_IF_ERROR(r.GetBytes(s.positions.data(), sizeof(float) * 3 * rows, "positions"));
  PM_RETURN_IF_ERROR(
      r.GetBytes(s.descriptors.data(), sizeof(float) * kFpfhBins * rows, "descriptors"));
  if (r.left() != sizeof(uint32_t)) {
    return DataLoss("signature has " + std::to_string(r.left()) +
                    " bytes before its checksum, "
                    "expected 4");
  }
  PM_RETURN_IF_ERROR(s.Validate());
  return s;
}

}  // namespace pointmark
