// Generated clouds shared by core tests: deterministic (by seed where random).
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include "core/geometry/affine_transform.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"
#include "core/watermark_bits.h"

namespace pointmark::testing {

#ifdef POINTMARK_FIXTURES  // set for every test binary (tests/CMakeLists.txt)
// A file of tests/fixtures.
inline std::string FixturePath(const std::string& name) {
  return std::string(POINTMARK_FIXTURES) + "/" + name;
}
#endif

// Parameters small enough for clouds of a few thousand points: w = 16, c = 3,
// u = 10 (a_min = 480), alpha = 0.002.
// Features bytes as format version 1 wrote them (no own-surface section),
// from version-2 bytes of features without offsets: the version field set to
// 1, the empty section (rule 0, 0 rows: 12 bytes) dropped, resealed.
inline std::string FeaturesAsVersionOne(const std::string& version_two) {
  std::string body = version_two.substr(0, version_two.size() - 32 - 12);
  const uint32_t one = 1;
  body.replace(8, 4, reinterpret_cast<const char*>(&one), 4);
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), sum.size());
  return body;
}

inline WatermarkParams SmallParams() {
  WatermarkParams p;
  p.bits = 16;
  p.chip_rate = 3;
  p.freq_usage = 10;
  p.strength = 0.002;
  return p;
}

// Embedding with a fixed copy nonce: statistical tests must not depend on
// the fresh nonce Embed draws by default (a seeded test, one outcome).
inline EmbedOptions FixedCopy(uint8_t seed = 1) {
  EmbedOptions o;
  o.copy_nonce = CopyNonce{seed};
  return o;
}

// Verification of a suspect left in place (no registration).
inline VerifyOptions InPlace() {
  VerifyOptions o;
  o.registration = RegistrationMode::kNone;
  return o;
}

// n points sampled uniformly on the smooth height field
// z = 0.2 sin(3x) cos(2y) over [0, 1]^2 (bbox diagonal about 1.43).
inline PointCloud WavySheet(int n, unsigned seed, bool colors = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  PointCloud c;
  c.positions.resize(n, 3);
  if (colors) c.colors.resize(n, 3);
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    c.positions.row(i) << x, y, 0.2 * std::sin(3 * x) * std::cos(2 * y);
    if (colors) c.colors.row(i) << std::round(40 + 170 * x), std::round(60 + 150 * y), 128;
  }
  return c;
}

// n nearly uniform points on the unit sphere (Fibonacci spiral), one per row;
// callers scale or bump them into their shapes.
inline Eigen::MatrixX3d FibonacciSphere(int n) {
  const double golden = 3.14159265358979323846 * (3 - std::sqrt(5.0));
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n;
    const double r = std::sqrt(1 - z * z);
    p.row(i) << r * std::cos(golden * i), r * std::sin(golden * i), z;
  }
  return p;
}

// A closed, asymmetric, bumpy surface (distinct PCA eigenvalues, no mirror
// symmetry), sampled on a Fibonacci spiral: a stand-in for a scan. Its
// bounding-box diagonal is about 6.
inline Eigen::MatrixX3d Blob(int n) {
  Eigen::MatrixX3d p = FibonacciSphere(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = p.row(i).transpose();
    const double bump = 1 + 0.25 * std::sin(3 * d.x() + 1) * std::cos(2 * d.y()) +
                        0.15 * d.z() * d.x() + 0.1 * std::sin(5 * d.z());
    p.row(i) = (bump * Eigen::Vector3d(2.0 * d.x(), 1.3 * d.y(), 0.8 * d.z())).transpose();
  }
  return p;
}

// A closed, star-shaped surface whose bumps and proportions depend on
// `seed`: distinct shapes for identification tests and benchmarks. n points
// at uniformly random directions, displaced by five random plane waves and
// stretched along the axes; bounding-box diagonal about 4-7.
inline Eigen::MatrixX3d BumpyBlob(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> u(0, 1);
  struct Wave {
    Eigen::Vector3d k;
    double amplitude, phase;
  };
  std::vector<Wave> waves(5);
  for (Wave& w : waves) {
    w.k =
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized() * (1.5 + 3.5 * u(rng));
    w.amplitude = 0.05 + 0.12 * u(rng);
    w.phase = 6.283185307179586 * u(rng);
  }
  const Eigen::Vector3d axes(1.5 + u(rng), 1 + 0.6 * u(rng), 0.6 + 0.5 * u(rng));
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    double r = 1;
    for (const Wave& w : waves) r += w.amplitude * std::sin(w.k.dot(d) + w.phase);
    p.row(i) = (r * d.cwiseProduct(axes)).transpose();
  }
  return p;
}

// A random similarity: uniformly random rotation, scale log-uniform in
// [min_scale, max_scale], translation N(0, 3^2) per axis.
inline AffineTransform RandomSimilarity(std::mt19937& rng, double min_scale = 0.4,
                                        double max_scale = 2.5) {
  std::normal_distribution<double> normal(0, 1);
  std::uniform_real_distribution<double> log_scale(std::log(min_scale), std::log(max_scale));
  const Eigen::Quaterniond q =
      Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
  AffineTransform t;
  t.linear = std::exp(log_scale(rng)) * q.toRotationMatrix();
  t.translation = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * 3;
  return t;
}

// n random samples of the height field z = 0.2 sin(3x) cos(2y) + 0.1 xy over
// [0, 1]^2: a smooth patch for the spectral tests and the eigen benchmark.
inline Eigen::MatrixX3d HeightFieldPatch(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    const double x = u(rng), y = u(rng);
    p.row(i) << x, y, 0.2 * std::sin(3 * x) * std::cos(2 * y) + 0.1 * x * y;
  }
  return p;
}

// The n points of `cloud` nearest to its point `center`: a compact surface patch.
inline Eigen::MatrixX3d NearestPatch(const Eigen::MatrixX3d& cloud, int center, int n) {
  std::vector<std::pair<double, int>> d(cloud.rows());
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
    d[i] = {(cloud.row(i) - cloud.row(center)).squaredNorm(), static_cast<int>(i)};
  }
  std::partial_sort(d.begin(), d.begin() + n, d.end());
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) = cloud.row(d[i].second);
  return p;
}

// n random points on a torus (major radius 1.5, minor 0.5) centred at
// `center`, uniform in area: clutter of a different shape.
inline Eigen::MatrixX3d Torus(int n, const Eigen::Vector3d& center, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 2 * 3.14159265358979323846), accept(0, 1);
  constexpr double kMajor = 1.5, kMinor = 0.5;
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n;) {
    const double a = u(rng), b = u(rng);
    // Area element is proportional to (R + r cos b): rejection sampling.
    if (accept(rng) * (kMajor + kMinor) > kMajor + kMinor * std::cos(b)) continue;
    const double ring = kMajor + kMinor * std::cos(b);
    p.row(i++) =
        (center + Eigen::Vector3d(ring * std::cos(a), kMinor * std::sin(b), ring * std::sin(a)))
            .transpose();
  }
  return p;
}

// Rows of `points` whose projection on `direction` is above the `drop`
// quantile: a half-space crop keeping 1 - drop of the points.
inline Eigen::MatrixX3d CropAlong(const Eigen::MatrixX3d& points, const Eigen::Vector3d& direction,
                                  double drop) {
  const Eigen::VectorXd h = points * direction.normalized();
  std::vector<double> sorted(h.data(), h.data() + h.size());
  std::sort(sorted.begin(), sorted.end());
  const double cut = sorted[static_cast<size_t>(drop * static_cast<double>(sorted.size()))];
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < h.size(); ++i) {
    if (h(i) >= cut) rows.push_back(i);
  }
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = points.row(rows[i]);
  return out;
}

// Laplacian of the cycle graph on n vertices: eigenvalues 2 - 2 cos(2 pi j / n),
// each j != 0 twice (repeated eigenvalues in one connected block).
inline Eigen::SparseMatrix<double> CycleLaplacian(int n) {
  std::vector<Eigen::Triplet<double>> triplets;
  for (int i = 0; i < n; ++i) {
    triplets.emplace_back(i, (i + 1) % n, -1.0);
    triplets.emplace_back((i + 1) % n, i, -1.0);
    triplets.emplace_back(i, i, 2.0);
  }
  Eigen::SparseMatrix<double> l(n, n);
  l.setFromTriplets(triplets.begin(), triplets.end());
  return l;
}

}  // namespace pointmark::testing
