// Attacks on point clouds: the distortions a watermark must survive (the
// paper's section 6.3), for tests, benchmarks and the CLI.
//
// Every attack takes a PointCloud and returns a new one; colors, when present,
// stay aligned with the points that survive. Attacks that draw random numbers
// are deterministic for a given seed: they use std::mt19937_64 (whose output
// sequence the C++ standard fixes) and their own integer-to-double mapping,
// never the implementation-defined std distributions. Rotations, tangent
// directions and the MLS projection also use std::sin, std::cos and std::exp,
// so outputs can differ in the last bits across math libraries.
//
// Inputs are checked: an empty cloud, non-finite coordinates, a color matrix
// whose row count is neither 0 nor the point count, and out-of-range options
// give kInvalidArgument with the rule and the numbers. No attack returns an
// empty cloud: one that would remove every point fails instead.
//
// Units: intensities, spacings and crop positions are relative (to the
// bounding box or the local point spacing), so an attack means the same on a
// cloud in millimetres and one in metres; translations are in the cloud's
// coordinate units.
//
// Scene attacks (clutter beside the model, single-view rescans) are declared
// in core/attacks/scene.h; the registry at the end runs them too.
//
// Thread safety: all functions are reentrant and share no mutable state.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/mls.h"
#include "core/geometry/point_cloud.h"

namespace pointmark {

// ---- Additive noise ------------------------------------------------------

struct NoiseOptions {
  // Every coordinate moves by U(-1, 1) * intensity * (largest bounding-box
  // extent): the paper's "intensity x max bbox extent = max displacement".
  // Range [0, 1]. Default 0.002. The RMS per coordinate is intensity *
  // extent / sqrt(3).
  double intensity = 0.002;
  uint64_t seed = 1;  // drives every random draw. Default 1.
};
Result<PointCloud> AddUniformNoise(const PointCloud& cloud, const NoiseOptions& options);

// ---- Point removal (simplification) ---------------------------------------

struct RemovalOptions {
  // Share of points removed, in [0, 100): exactly round(percent * N / 100)
  // points, a uniformly random subset. Default 50 (the paper's Figure 12).
  double percent = 50;
  uint64_t seed = 1;  // drives every random draw. Default 1.
};
// The surviving points keep their original relative order.
Result<PointCloud> RemoveRandomPoints(const PointCloud& cloud, const RemovalOptions& options);

// ---- Resampling ------------------------------------------------------------

struct ResampleOptions {
  // Share of the surface resampled, in (0, 1]. 1 replaces every point; below
  // 1, only the round(fraction * N) points nearest to a random original point
  // (a ball around it, like the paper's brush tool) are replaced and the rest
  // are kept as they are. Default 1.
  double fraction = 1.0;
  // Each new point starts from a random original point of the resampled area,
  // moved in its tangent plane by a random direction and a length drawn
  // uniformly from [min_offset, max_offset] times the local spacing, then is
  // projected onto the MLS surface of the original. 0 < min_offset <=
  // max_offset <= 2. Defaults 0.3 and 0.7.
  double min_offset = 0.3;
  double max_offset = 0.7;
  // Neighbours that define the tangent plane (PCA) and the local spacing
  // (r_k * sqrt(pi / k), r_k the distance to the k-th neighbour: the spacing
  // of a uniform sample with that density). Range [3, 64]; the cloud needs
  // more points than this. Default 10.
  int neighbors = 10;
  // The projection (see core/mls.h). Default: its own defaults.
  MlsOptions mls = {};
  uint64_t seed = 1;  // drives every random draw. Default 1.
};
// Returns as many points as the input; a replaced point takes the color of the
// original point it started from. Progress stage: "mls" (from the projection).
Result<PointCloud> ResampleSurface(const PointCloud& cloud, const ResampleOptions& options,
                                   const Progress& progress = {});

// ---- Cropping --------------------------------------------------------------

struct HalfSpaceCropOptions {
  // The plane's normal (any non-zero length; normalized). Points far along it
  // are cut away. Default +x.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  // Share of points cut away, in [0, 100). Default 15.
  double percent = 15;
};
// Keeps the points with (p - centroid) . n <= offset, n the unit direction and
// offset chosen (midway between two consecutive projections) so that exactly
// round(percent * N / 100) points lie beyond the plane; when several points
// share the projection at the cut, all of them are kept and fewer are removed.
// Surviving points keep their order.
Result<PointCloud> CropHalfSpace(const PointCloud& cloud, const HalfSpaceCropOptions& options);

struct BoxCropOptions {
  // The kept box, per axis as fractions of the bounding box (0 = min, 1 =
  // max), 0 <= min_fraction < max_fraction <= 1, bounds inclusive. Default:
  // x and y in [0, 0.5], all of z (a quarter crop).
  Eigen::Vector3d min_fraction = Eigen::Vector3d::Zero();
  Eigen::Vector3d max_fraction = Eigen::Vector3d(0.5, 0.5, 1.0);
};
// Keeps the points inside the box, in order; fails if the box holds none.
Result<PointCloud> CropBox(const PointCloud& cloud, const BoxCropOptions& options);

// ---- Similarity and affine transforms ---------------------------------------

struct SimilarityOptions {
  // true: a uniformly random rotation (Haar measure on SO(3)) drawn from
  // `seed`, ignoring axis and angle. Default true.
  bool random_rotation = true;
  // Rotation axis (any non-zero length) and angle in degrees, used when
  // random_rotation is false. Defaults +z and 30.
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double angle_degrees = 30;
  // Uniform scale factor, > 0. Default 1.
  double scale = 1;
  // In the cloud's coordinate units. Default 0.
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  uint64_t seed = 1;  // drives every random draw. Default 1.
};
// p' = scale * R * p + translation (about the coordinate origin).
Result<PointCloud> ApplySimilarity(const PointCloud& cloud, const SimilarityOptions& options);

struct AffineOptions {
  // p' = linear * p + translation. `linear` must be invertible:
  // |det| > 1e-12 * max|entry|^3. Defaults: identity and 0.
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};
Result<PointCloud> ApplyAffine(const PointCloud& cloud, const AffineOptions& options);

// RandomAffine's magnitude where callers need one (the CLI, the combined attack).
inline constexpr double kDefaultAffineMagnitude = 0.1;

// A random well-conditioned linear map linear = I + magnitude * K, K with
// independent U(-1, 1) entries (shear, anisotropic scale and a small rotation
// together), translation 0. magnitude in [0, 0.25]; since ||K||_2 <= 3, the
// condition number is at most (1 + 3 m) / (1 - 3 m) <= 7.
Result<AffineOptions> RandomAffine(uint64_t seed, double magnitude);

// ---- Smoothing ----------------------------------------------------------------

// Both smoothers work on the symmetric kNN graph of the input (core/knn_graph.h,
// built once) with uniform weights: a step with factor f moves every point
// simultaneously by f * (mean of its graph neighbours - point).
struct LaplacianSmoothingOptions {
  int iterations = 10;  // [0, 10000]. Default 10.
  double lambda = 0.5;  // (0, 1]. Default 0.5.
  int neighbors = 8;    // k of the graph, [1, 64]; the cloud needs k+1 points. Default 8.
};
// Progress stage: "smoothing" (per iteration; cancellation polled there too).
Result<PointCloud> SmoothLaplacian(const PointCloud& cloud,
                                   const LaplacianSmoothingOptions& options,
                                   const Progress& progress = {});

struct TaubinSmoothingOptions {
  int iterations = 10;  // [0, 10000], each a lambda step then a mu step. Default 10.
  double lambda = 0.5;  // (0, 1]. Default 0.5.
  // Negative "unshrinking" factor, -1 <= mu < -lambda (Taubin's condition for
  // a low-pass filter that does not shrink). Default -0.53.
  double mu = -0.53;
  int neighbors = 8;  // as LaplacianSmoothingOptions. Default 8.
};
Result<PointCloud> SmoothTaubin(const PointCloud& cloud, const TaubinSmoothingOptions& options,
                                const Progress& progress = {});

// ---- Quantization and reordering --------------------------------------------

struct QuantizationOptions {
  // Bits per axis, [1, 32]: every coordinate snaps to the nearest of 2^bits
  // evenly spaced values spanning the bounding box on that axis (both ends
  // included), so the error is at most half a step, extent / (2^bits - 1) / 2.
  // Default 8: an independent implementation measured C = 1.0 at 8 bits.
  int bits = 8;
};
Result<PointCloud> QuantizeCoordinates(const PointCloud& cloud, const QuantizationOptions& options);

struct ShuffleOptions {
  uint64_t seed = 1;  // drives every random draw. Default 1.
};
// A uniformly random permutation of the points (colors follow).
Result<PointCloud> ShufflePoints(const PointCloud& cloud, const ShuffleOptions& options);

// ---- The paper's combined attack (Figure 16) ---------------------------------

// Applied in the paper's order, each step on the previous step's output and
// with its own seed derived from `seed`.
struct CombinedAttackOptions {
  double removal_percent = 25;  // 1. random removal (the paper kept 75 %). Default 25.
  double crop_percent = 15;     // 2. half-space crop of this share of the rest. Default 15.
  Eigen::Vector3d crop_direction = Eigen::Vector3d::UnitX();  // its direction. Default +x.
  double noise_intensity = 0.002;  // 3. uniform noise (NoiseOptions). Default 0.002.
  double affine_magnitude = kDefaultAffineMagnitude;  // 4. RandomAffine's. Default 0.1.
  uint64_t seed = 1;                                  // drives every random draw. Default 1.
};
Result<PointCloud> CombinedAttack(const PointCloud& cloud, const CombinedAttackOptions& options);

// ---- Registry: attacks by name with string parameters (for the CLI) ---------

struct AttackParam {
  std::string name;
  std::string default_value;  // as the CLI would write it
  std::string description;    // meaning, units and range
};

struct AttackInfo {
  std::string name;
  std::string description;  // one line
  std::vector<AttackParam> params;
};

struct AttackSpec {
  std::string name;
  // Parameter name -> value; absent parameters take their defaults. Numbers
  // are plain decimal ("0.002", "1e-3"); vectors are comma-separated
  // ("0,0,1"); directions also accept "x", "-y", ... and "random" (a uniform
  // unit vector drawn from `seed`).
  std::map<std::string, std::string> params;
  uint64_t seed = 1;  // every random choice of the attack derives from it
};

// Every attack RunAttack knows, in a fixed order.
std::vector<AttackInfo> ListAttacks();

// Runs the named attack. Unknown names or parameters, unparsable values and
// out-of-range values give kInvalidArgument naming the attack, the parameter
// and the rule. `progress` reaches the attacks that report it.
Result<PointCloud> RunAttack(const PointCloud& cloud, const AttackSpec& spec,
                             const Progress& progress = {});

}  // namespace pointmark
