// Attacks that put the model in a scene or rescan it: clutter of unrelated
// geometry next to it, and a single-view rescan that keeps only what one
// viewpoint sees. They make the suspects of issue 11 ("suspects in the wild")
// for the lab's wild bench and the tests.
//
// The conventions of core/attacks/attacks.h hold: inputs are checked (empty
// clouds, non-finite coordinates, mismatched colors, out-of-range options give
// kInvalidArgument naming the rule and the numbers), random draws come from
// std::mt19937_64 with our own mappings so outputs are deterministic by seed
// (up to the last bits of std::sin, std::cos, std::log and std::sqrt across
// math libraries), and no attack returns an empty cloud.
//
// Normals: PointCloud holds positions and colors only, so these attacks
// neither read nor write normals. A file written from their output (the lab
// CLI writes a fresh file whenever the point count changes) has positions and
// colors; re-estimate normals downstream if a consumer needs them.
//
// Thread safety: reentrant, no shared mutable state.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "base/status.h"
#include "core/geometry/point_cloud.h"

namespace pointmark {

// ---- Clutter -----------------------------------------------------------------

struct ClutterOptions {
  // Clutter points per model point: exactly round(ratio * N) points are
  // appended. Range [0, 4]; 0 returns the cloud unchanged. Default 1 (as many
  // clutter points as the model has).
  double ratio = 1;
  uint64_t seed = 1;  // drives every random draw. Default 1.
};

// Returns the input's rows first and unchanged (positions and colors), then
// round(ratio * N) points sampled uniformly at random on a few random
// primitives: tori, closed boxes, closed cylinders and at most one wavy
// ground sheet (round(2 * ratio) primitives or one more, at least one: 2-3
// at ratio 1).
// Each primitive is sized so that its sample has about the model's median
// point spacing, within 0.3 to 1 model bounding-box diagonals, and is placed
// along a random direction from the model just far enough that its bounding
// box is disjoint from the model's, with a gap of 5 % of the model's diagonal
// (the sheet lies beyond one face of the model's box, like a floor or a
// wall); primitives are also kept off each other's boxes where 20 pushes
// outward suffice. The clutter's bounding boxes never meet the model's.
// Colors: when the input has colors, each primitive gets one grey level, 96
// to 160 of 255 (divided by 255 when every input channel is in [0, 1]).
Result<PointCloud> AddClutter(const PointCloud& cloud, const ClutterOptions& options);

// ---- Single-view rescan ------------------------------------------------------

struct SingleViewOptions {
  // true: the viewpoint direction is a uniform random unit vector drawn from
  // `seed`, ignoring `direction`. Default true.
  bool random_direction = true;
  // Direction from the cloud towards the camera (any finite non-zero length),
  // used when random_direction is false. Default +z.
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
  // Depth-buffer cell size as a fraction of the bounding-box diagonal, in
  // (0, 0.1]. The cell used is the larger of this and 2.5 median point
  // spacings, so that a sparse cloud's front surface covers every cell it
  // projects to and the back does not show through. Default 0.01.
  double cell_fraction = 0.01;
  // A point is kept when its depth is at most the front-most depth in its
  // cell plus this many cells, so a visible surface keeps its full density up
  // to slopes of about atan(tolerance) against the image plane and is thinned
  // beyond. Parts thinner than this show their back side. Range [0, 10].
  // Default 2.5 (slopes to 68 degrees; a sphere keeps 44 % of its points where
  // 50 % face the camera, against 37 % at 1.5 cells).
  double depth_tolerance = 2.5;
  // Scanner noise: every kept point moves along the viewing direction by a
  // normal draw with this standard deviation, as a fraction of the
  // bounding-box diagonal (range error, as a range scanner's). Range
  // [0, 0.05]. Default 0 (no noise).
  double noise_sigma = 0;
  uint64_t seed = 1;  // drives every random draw. Default 1.
};

// An orthographic rescan from one side: the points are binned on a square
// grid in the image plane perpendicular to the viewing direction (a camera at
// infinity), and only those near the front-most depth of their cell survive,
// in their original order with their colors. On a closed surface this keeps
// roughly 35-55 % of the points, depending on the shape and the view
// (tests/core/scene_attacks_test.cc measures it). Never empty: the front-most
// point of every occupied cell is kept.
Result<PointCloud> ScanFromViewpoint(const PointCloud& cloud, const SingleViewOptions& options);

}  // namespace pointmark
