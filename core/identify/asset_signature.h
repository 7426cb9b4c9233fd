// The part of an escrowed asset that "identify the source" (asset_index.h)
// searches: a bounded set of the asset's local shape descriptors (FPFH,
// core/extract/fpfh.h) with their positions, and the numbers that tell a
// suspect in any pose and scale which voxel size to describe itself at.
//
// Scale levels. Descriptors are only comparable when both clouds were
// downsampled at the same voxel relative to the object. A suspect's scale is
// unknown, but its median point spacing scales with it (a copy of a scan keeps
// its points per unit of surface), so the voxel is expressed in spacings:
// voxel = spacing * LevelRatio(level), LevelRatio(k) = 2^(k/2). An asset's
// level is the one nearest to `voxel_fraction` of its bounding-box diagonal
// (as global registration's original features), so every asset has about the
// same number of voxels whatever its size, and a suspect needs descriptors at
// only the handful of levels the index holds (not one voxel per asset).
//
// Units: positions, spacing, voxel and diagonal are in the asset's units;
// positions are relative to `centroid` (float32 keeps them exact enough for
// a similarity fit whatever the coordinates' offset).
//
// Thread safety: plain values; the functions are reentrant (descriptors are
// computed on `threads` worker threads, see base/parallel.h).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>

#include "base/status.h"
#include "core/extract/fpfh.h"

namespace pointmark {

// Version of the signature's binary format (spec: docs/record-format.md,
// "Asset signature").
inline constexpr uint32_t kSignatureFormatVersion = 1;
// Scale levels are 0..kMaxSignatureLevel (voxel from 1 to 2^20 spacings).
inline constexpr int kMaxSignatureLevel = 40;

// The voxel / spacing ratio of scale level `level`: 2^(level / 2).
double LevelRatio(int level);

struct SignatureOptions {
  // Target voxel as a fraction of the bounding-box diagonal, snapped to the
  // nearest scale level. Default 0.03 (coarser than global registration's
  // 0.02: a wider context makes descriptors more distinctive among many
  // assets, measured in bench/identify_bench.cc).
  double voxel_fraction = 0.03;
  // Neighbours for the PCA normals of the downsampled points. Default 16.
  int normal_neighbors = 16;
  // FPFH radius in voxels. Default 5.
  double feature_radius_voxels = 5;
  // Descriptors kept (farthest-point subset of the downsampled points when
  // there are more). The signature takes 144 bytes per descriptor plus a
  // 104-byte header: about 144 KB for the default 1000.
  int max_descriptors = 1000;
  // The asset needs at least this many downsampled points. Default 30.
  int min_points = 30;
  // Worker threads for normals and descriptors (0 = all cores). Default 0.
  int threads = 0;
  Status Validate() const;
};

struct AssetSignature {
  int level = 0;              // scale level: voxel = spacing * LevelRatio(level)
  int normal_neighbors = 16;  // as computed (Rank describes suspects the same way)
  double feature_radius_voxels = 5;
  double spacing = 0;              // median nearest-neighbour spacing of the full asset
  double voxel = 0;                // downsampling voxel used for the descriptors
  double diagonal = 0;             // bounding-box diagonal of the full asset
  int64_t point_count = 0;         // points of the full asset
  int32_t downsampled_points = 0;  // voxels before the subset was taken
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  // of the full asset
  // One row per descriptor: the downsampled point's position minus `centroid`.
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> positions;
  FpfhMatrix descriptors;  // row i describes positions.row(i)
  // The structural checks ParseSignature applies (finite values, positive
  // spacing and voxel, level in range, matching row counts, at least 1 row).
  Status Validate() const;
};

// The signature of an asset (N x 3 points, any units). Deterministic.
// Errors: kInvalidArgument for non-finite points or options out of range;
// kFailedPrecondition for a degenerate asset (fewer than 3 points, collinear
// or coplanar, mostly duplicates, fewer than `min_points` voxels).
// Cost: one voxel downsampling, normals and FPFH: about 0.1 s for 35k points.
Result<AssetSignature> ComputeAssetSignature(const Eigen::MatrixX3d& points,
                                             const SignatureOptions& options = {});

// Little-endian bytes closed by a CRC-32 (format: docs/record-format.md).
// kInvalidArgument when the signature fails Validate().
Result<std::string> SerializeSignature(const AssetSignature& signature);

// Errors: kDataLoss for truncation, a length or checksum mismatch, trailing
// bytes or counts that do not fit; kInvalidArgument for a wrong magic, an
// unsupported version or values that fail Validate() (the message names the
// field). Never reads past `bytes`.
Result<AssetSignature> ParseSignature(std::string_view bytes);

}  // namespace pointmark
