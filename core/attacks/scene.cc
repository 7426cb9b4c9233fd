// Scene attacks: clutter beside the model, and a single-view rescan.
#include "core/attacks/scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "core/attacks/attack_internal.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/point_spacing.h"

namespace pointmark {

using attack_internal::CheckCloud;
using attack_internal::CheckRange;
using attack_internal::Random;

namespace {

constexpr double kPi = std::numbers::pi;

// Median nearest-neighbour spacing of the cloud; 0 when it cannot be measured.
Result<double> Spacing(const Eigen::MatrixX3d& positions) {
  PM_ASSIGN_OR_RETURN(const KdTree tree, KdTree::Build(positions));
  return MedianSpacing(tree);
}

// ---- Clutter primitives ----------------------------------------------------

enum class Shape { kTorus, kBox, kCylinder, kSheet };

// One primitive at unit size (largest extent about 1, centred near the
// origin); Sample() draws area-uniform points on it.
struct Primitive {
  Shape shape = Shape::kTorus;
  // Torus: major and minor radius. Box: the three sides. Cylinder: radius and
  // height. Sheet: wave amplitude and the two spatial frequencies.
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double phase_x = 0, phase_y = 0;  // sheet only

  static Primitive Draw(Shape shape, Random* random) {
    Primitive p;
    p.shape = shape;
    switch (shape) {
      case Shape::kTorus:
        p.size = {0.35, 0.35 * (0.25 + 0.25 * random->Uniform()), 0};
        break;
      case Shape::kBox:
        p.size = {1.0, 0.4 + 0.6 * random->Uniform(), 0.4 + 0.6 * random->Uniform()};
        break;
      case Shape::kCylinder:
        p.size = {0.15 + 0.15 * random->Uniform(), 1.0, 0};
        break;
      case Shape::kSheet:
        p.size = {0.03 + 0.03 * random->Uniform(), 1.0 + 1.5 * random->Uniform(),
                  1.0 + 1.5 * random->Uniform()};
        p.phase_x = 2 * kPi * random->Uniform();
        p.phase_y = 2 * kPi * random->Uniform();
        break;
    }
    return p;
  }

  // Surface area at unit size (the sheet's waves are ignored: they add up to
  // about 20 %, so a sheet comes out a little sparser than asked).
  double Area() const {
    const Eigen::Vector3d& s = size;
    switch (shape) {
      case Shape::kTorus:
        return 4 * kPi * kPi * s.x() * s.y();
      case Shape::kBox:
        return 2 * (s.x() * s.y() + s.y() * s.z() + s.z() * s.x());
      case Shape::kCylinder:
        return 2 * kPi * s.x() * s.y() + 2 * kPi * s.x() * s.x();
      case Shape::kSheet:
        return 1.0;
    }
    return 1.0;
  }

  Eigen::Vector3d Sample(Random* random) const {
    const Eigen::Vector3d& s = size;
    switch (shape) {
      case Shape::kTorus: {
        // Rejection on the area element (R + r cos v) makes it area-uniform.
        while (true) {
          const double u = 2 * kPi * random->Uniform(), v = 2 * kPi * random->Uniform();
          const double ring = s.x() + s.y() * std::cos(v);
          if (random->Uniform() * (s.x() + s.y()) > ring) continue;
          return {ring * std::cos(u), ring * std::sin(u), s.y() * std::sin(v)};
        }
      }
      case Shape::kBox: {
        // A face pair chosen by area, then a uniform point on one of the two.
        const double areas[3] = {s.y() * s.z(), s.z() * s.x(), s.x() * s.y()};
        double pick = random->Uniform() * (areas[0] + areas[1] + areas[2]);
        int axis = 0;
        while (axis < 2 && pick >= areas[axis]) pick -= areas[axis++];
        Eigen::Vector3d p;
        for (int a = 0; a < 3; ++a) p[a] = s[a] * (random->Uniform() - 0.5);
        p[axis] = (random->Uniform() < 0.5 ? -0.5 : 0.5) * s[axis];
        return p;
      }
      case Shape::kCylinder: {
        const double radius = s.x(), height = s.y();
        const double side = 2 * kPi * radius * height, caps = 2 * kPi * radius * radius;
        const double angle = 2 * kPi * random->Uniform();
        if (random->Uniform() * (side + caps) < side) {
          return {radius * std::cos(angle), radius * std::sin(angle),
                  height * (random->Uniform() - 0.5)};
        }
        const double r = radius * std::sqrt(random->Uniform());
        const double z = (random->Uniform() < 0.5 ? -0.5 : 0.5) * height;
        return {r * std::cos(angle), r * std::sin(angle), z};
      }
      case Shape::kSheet: {
        // z = a sin(2 pi f x + phase) cos(2 pi g y + phase'): rejection on the
        // area element sqrt(1 + |grad z|^2) against its bound.
        const double amplitude = s.x(), fx = 2 * kPi * s.y(), fy = 2 * kPi * s.z();
        const double bound = std::sqrt(1 + amplitude * amplitude * (fx * fx + fy * fy));
        while (true) {
          const double x = random->Uniform() - 0.5, y = random->Uniform() - 0.5;
          const double sx = std::sin(fx * x + phase_x), cx = std::cos(fx * x + phase_x);
          const double sy = std::sin(fy * y + phase_y), cy = std::cos(fy * y + phase_y);
          const double gx = amplitude * fx * cx * cy, gy = -amplitude * fy * sx * sy;
          if (random->Uniform() * bound > std::sqrt(1 + gx * gx + gy * gy)) continue;
          return {x, y, amplitude * sx * cy};
        }
      }
    }
    return Eigen::Vector3d::Zero();
  }
};

bool BoxesOverlap(const BoundingBox& a, const BoundingBox& b) {
  return (a.min.array() <= b.max.array()).all() && (b.min.array() <= a.max.array()).all();
}

// The share of `total` for each weight, by largest remainder (sums to total).
std::vector<Eigen::Index> Apportion(const std::vector<double>& weights, Eigen::Index total) {
  double sum = 0;
  for (double w : weights) sum += w;
  std::vector<Eigen::Index> counts(weights.size());
  std::vector<std::pair<double, size_t>> remainders;
  Eigen::Index given = 0;
  for (size_t k = 0; k < weights.size(); ++k) {
    const double exact = static_cast<double>(total) * weights[k] / sum;
    counts[k] = static_cast<Eigen::Index>(std::floor(exact));
    given += counts[k];
    remainders.push_back({exact - std::floor(exact), k});
  }
  // Ties go to the earlier primitive: stable and deterministic.
  std::stable_sort(remainders.begin(), remainders.end(),
                   [](const auto& x, const auto& y) { return x.first > y.first; });
  for (size_t r = 0; given < total; ++r, ++given) ++counts[remainders[r % weights.size()].second];
  return counts;
}

}  // namespace

Result<PointCloud> AddClutter(const PointCloud& cloud, const ClutterOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  PM_RETURN_IF_ERROR(CheckRange("ratio", options.ratio, 0.0, 4.0));
  const Eigen::Index n = cloud.size();
  const auto count =
      static_cast<Eigen::Index>(std::llround(options.ratio * static_cast<double>(n)));
  if (count == 0) return cloud;
  const BoundingBox model_box = ComputeBoundingBox(cloud.positions);
  const double diagonal = model_box.Diagonal();
  if (!(diagonal > 0)) {
    return InvalidArgument("clutter needs a cloud with an extent: all " + std::to_string(n) +
                           " points coincide");
  }
  PM_ASSIGN_OR_RETURN(const double spacing, Spacing(cloud.positions));

  Random random(options.seed);
  // 2-3 primitives at ratio 1; more clutter, more primitives.
  const int primitives = std::max(
      1, static_cast<int>(std::lround(2 * options.ratio)) + static_cast<int>(random.Below(2)));
  std::vector<Primitive> shapes;
  std::vector<double> weights;
  bool has_sheet = false;
  for (int k = 0; k < primitives; ++k) {
    auto shape = static_cast<Shape>(random.Below(has_sheet ? 3 : 4));
    has_sheet = has_sheet || shape == Shape::kSheet;
    shapes.push_back(Primitive::Draw(shape, &random));
    weights.push_back(0.5 + random.Uniform());
  }
  const std::vector<Eigen::Index> counts = Apportion(weights, count);

  PointCloud out;
  out.positions.resize(n + count, 3);
  out.positions.topRows(n) = cloud.positions;
  const bool colors = cloud.has_colors();
  // Grey on the input's own color scale.
  const double color_scale =
      colors && cloud.colors.minCoeff() >= 0 && cloud.colors.maxCoeff() <= 1 ? 1.0 / 255 : 1.0;
  if (colors) {
    out.colors.resize(n + count, 3);
    out.colors.topRows(n) = cloud.colors;
  }
  const Eigen::Vector3d model_center = 0.5 * (model_box.min + model_box.max);
  const Eigen::Vector3d model_half = 0.5 * (model_box.max - model_box.min);
  const double gap = 0.05 * diagonal;
  std::vector<BoundingBox> placed = {model_box};
  Eigen::Index row = n;
  for (size_t k = 0; k < shapes.size(); ++k) {
    const Primitive& shape = shapes[k];
    // A random sample with the model's median spacing has density
    // ln 2 / (pi s^2) (nearest-neighbour law of a uniform random sample).
    double length = 0.6 * diagonal;
    if (spacing > 0) {
      const double area = static_cast<double>(counts[k]) * kPi * spacing * spacing / std::log(2.0);
      length = std::sqrt(area / shape.Area());
    }
    length = std::clamp(length, 0.3 * diagonal, diagonal);

    Eigen::Matrix3d rotation;
    Eigen::Vector3d direction;
    if (shape.shape == Shape::kSheet) {
      // Beyond one face of the model's box, normal to it: a floor or a wall.
      const int axis = static_cast<int>(random.Below(3));
      const double sign = random.Uniform() < 0.5 ? -1.0 : 1.0;
      rotation.setZero();  // local z onto `axis`, x and y onto the next two (cyclic)
      rotation(axis, 2) = 1;
      rotation((axis + 1) % 3, 0) = 1;
      rotation((axis + 2) % 3, 1) = 1;
      direction = sign * Eigen::Vector3d::Unit(axis);
    } else {
      rotation = random.Rotation();
      direction = random.UnitVector();
    }
    const double grey = color_scale * (96 + 64 * random.Uniform());
    if (counts[k] == 0) continue;

    Eigen::MatrixX3d points(counts[k], 3);
    for (Eigen::Index i = 0; i < counts[k]; ++i) {
      points.row(i) = (length * (rotation * shape.Sample(&random))).transpose();
    }
    BoundingBox box = ComputeBoundingBox(points);
    const Eigen::Vector3d center = 0.5 * (box.min + box.max);
    const Eigen::Vector3d half = 0.5 * (box.max - box.min);
    // The smallest push along `direction` that separates the boxes on some
    // axis, plus the gap.
    double push = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (std::abs(direction[a]) > 1e-6) {
        push = std::min(push, (model_half[a] + half[a] + gap) / std::abs(direction[a]));
      }
    }
    auto box_at = [&](double t) {
      const Eigen::Vector3d shift = model_center + t * direction - center;
      return BoundingBox{box.min + shift, box.max + shift};
    };
    for (int tries = 0; tries < 20; ++tries) {
      const BoundingBox candidate = box_at(push);
      const bool free = std::none_of(placed.begin() + 1, placed.end(), [&](const BoundingBox& b) {
        return BoxesOverlap(b, candidate);
      });
      if (free) break;
      push += 0.25 * diagonal;
    }
    box = box_at(push);
    const Eigen::Vector3d shift = model_center + push * direction - center;
    placed.push_back(box);
    out.positions.middleRows(row, counts[k]) = points.rowwise() + shift.transpose();
    if (colors) out.colors.middleRows(row, counts[k]).setConstant(grey);
    row += counts[k];
  }
  return out;
}

Result<PointCloud> ScanFromViewpoint(const PointCloud& cloud, const SingleViewOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  PM_RETURN_IF_ERROR(CheckRange("cell_fraction", options.cell_fraction, 0.001, 0.1));
  PM_RETURN_IF_ERROR(CheckRange("depth_tolerance", options.depth_tolerance, 0.0, 10.0));
  PM_RETURN_IF_ERROR(CheckRange("noise_sigma", options.noise_sigma, 0.0, 0.05));
  Random random(options.seed);
  Eigen::Vector3d view;
  if (options.random_direction) {
    view = random.UnitVector();
  } else {
    const double length = options.direction.norm();
    if (!(length > 0) || !std::isfinite(length)) {
      return InvalidArgument("direction must be a finite non-zero vector");
    }
    view = options.direction / length;
  }
  const double diagonal = ComputeBoundingBox(cloud.positions).Diagonal();
  if (!(diagonal > 0)) return cloud;  // a single location: nothing hides anything
  PM_ASSIGN_OR_RETURN(const double spacing, Spacing(cloud.positions));
  const double cell = std::max(options.cell_fraction * diagonal, 2.5 * spacing);

  // Image-plane axes perpendicular to the view; depth grows away from the camera.
  const Eigen::Vector3d helper =
      std::abs(view.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d axis_u = view.cross(helper).normalized();
  const Eigen::Vector3d axis_v = view.cross(axis_u);
  const Eigen::VectorXd u = cloud.positions * axis_u;
  const Eigen::VectorXd v = cloud.positions * axis_v;
  const Eigen::VectorXd depth = -(cloud.positions * view);
  const double u0 = u.minCoeff(), v0 = v.minCoeff();
  // At most diagonal / cell + 1 <= 1001 cells per side: a dense buffer.
  const auto cells_u = static_cast<Eigen::Index>(std::floor((u.maxCoeff() - u0) / cell)) + 1;
  const auto cells_v = static_cast<Eigen::Index>(std::floor((v.maxCoeff() - v0) / cell)) + 1;
  const Eigen::Index n = cloud.size();
  std::vector<Eigen::Index> cell_of(n);
  std::vector<double> front(cells_u * cells_v, std::numeric_limits<double>::infinity());
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto iu = std::min(cells_u - 1, static_cast<Eigen::Index>((u[i] - u0) / cell));
    const auto iv = std::min(cells_v - 1, static_cast<Eigen::Index>((v[i] - v0) / cell));
    cell_of[i] = iu * cells_v + iv;
    front[cell_of[i]] = std::min(front[cell_of[i]], depth[i]);
  }
  const double tolerance = options.depth_tolerance * cell;
  std::vector<int> kept;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (depth[i] <= front[cell_of[i]] + tolerance) kept.push_back(static_cast<int>(i));
  }
  PointCloud out = attack_internal::SelectRows(cloud, kept);
  if (options.noise_sigma > 0) {
    const double sigma = options.noise_sigma * diagonal;
    for (Eigen::Index i = 0; i < out.size(); ++i) {
      // Box-Muller from our uniforms; 1 - U is in (0, 1], so the log is finite.
      const double radius = std::sqrt(-2 * std::log(1 - random.Uniform()));
      const double normal = radius * std::cos(2 * kPi * random.Uniform());
      out.positions.row(i) += (sigma * normal * view).transpose();
    }
  }
  return out;
}

}  // namespace pointmark
