// `pointmark-lab bench wild`: suspects as found in the wild (issue 11). The
// model is marked once; then, for every attack class and seed, a suspect is
// made from the marked cloud (crop, clutter, single view, the paper's
// combined and affine attacks, quantization), put in a random pose the bench
// knows, and verified with automatic registration and no correspondences.
// The table gives per class the share decided present, the p-values, the
// registration methods, the registration error against the known pose and
// the time of Verify.
//
// Reproducible: every random draw derives from (class name, seed) alone, so a
// class's suspects do not change when classes are added or --seeds grows.
// Thread safety: RunWildBench runs one suspect at a time; Verify and Embed use
// up to `threads` threads of their own. The helpers below are reentrant.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/geometry/affine_transform.h"
#include "core/geometry/point_cloud.h"

namespace pointmark::lab {

struct WildBenchOptions {
  std::string model;  // cloud file to mark and attack
  int seeds = 20;     // seeds 1..seeds per class, >= 1. Default 20.
  // alpha of the one embedding; every other parameter is WatermarkParams'
  // default. In (0, 0.1]. Default 0.002.
  double strength = 0.002;
  int threads = 0;  // 0 = hardware concurrency
  // The command line printed above the table (the caller's argv). Default:
  // none printed.
  std::string command;
};

// Writes one Markdown section (the table and its legend) to `out`; one
// progress line per suspect goes to `log`. A suspect whose attack or Verify
// fails is counted as not present and its error noted in the table; only
// reading the model and embedding abort the bench.
Status RunWildBench(const WildBenchOptions& options, std::ostream& out, std::ostream& log);

// The attack classes, in table order: "crop-half+similarity",
// "crop-quarter+similarity", "combined+similarity", "clutter1x+similarity",
// "clutter2x+similarity", "single-view+similarity", "affine",
// "quantized-8bit-in-place", "none+similarity".
const std::vector<std::string>& WildAttackClasses();

// A suspect and the map that took the marked cloud's coordinates to it:
// suspect point = original_to_suspect(marked point) for every row that comes
// from the marked cloud (up to the attack's own noise or rounding).
struct WildSuspect {
  PointCloud cloud;
  AffineTransform original_to_suspect;
};

// The suspect of `attack_class` for `seed`, made from `marked`. Deterministic.
// kInvalidArgument for an unknown class (naming the known ones) or what the
// attack itself rejects.
Result<WildSuspect> MakeWildSuspect(const PointCloud& marked, std::string_view attack_class,
                                    uint64_t seed);

// How far a registration is from the truth: C = suspect_to_original o
// original_to_suspect should be the identity. M is C's linear part.
struct RegistrationError {
  // Angle of the rotation nearest M (polar decomposition), degrees; 180 when
  // det M < 0 (a mirror image).
  double rotation_degrees = 0;
  double scale_error = 0;   // |cbrt(|det M|) - 1|
  double linear_error = 0;  // ||M - I||_2, the largest singular value of M - I
  // |C(at) - at| / diagonal: the displacement left at `at` (the original's
  // centroid), as a fraction of the diagonal.
  double translation_error = 0;
};
RegistrationError MeasureRegistrationError(const AffineTransform& suspect_to_original,
                                           const AffineTransform& original_to_suspect,
                                           const Eigen::Vector3d& at, double diagonal);

}  // namespace pointmark::lab
