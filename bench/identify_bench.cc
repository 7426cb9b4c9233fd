// Identification benchmark (core/identify/asset_index.h): how often the
// true source of a suspect found in the wild ranks first / in the top 5 among
// >= 1000 escrowed assets, how long a Rank takes, what the index costs, and
// whether suspects that were never escrowed score apart from true matches.
//
// Assets:
//  - real: non-overlapping pieces of the scenes in the data folder (mug,
//    rs1, table: recursive median splits of each scene into pieces of
//    3k-12k points; nearly flat pieces, third PCA spread < 5 % of the first,
//    are dropped, since no shape test can tell one patch of floor from
//    another; about half are), plus bunny and parasaurolophus
//    whole. A slab of each scene (the last 15 % along its longest axis) is
//    held out: its pieces are never indexed and serve as never-escrowed
//    suspects and as clutter.
//  - generated, to reach --assets: bumpy blobs, terrains (height fields of
//    random bumps) and assemblies (boxes, cylinders and spheres on a ground
//    patch), 3k-30k points, 0.05 % noise. 783k scene points cannot give 1000
//    non-overlapping pieces of >= 3k points (at most 261).
//
// Suspects (each then moved by a random similarity, scale 0.5-2):
//   crop50    half-space crop keeping 50 %
//   clutter1x the asset next to as many points of unrelated geometry
//   view      single view: points visible from a random direction (z-buffer)
//   thin+noise 50 % of the points removed at random, Gaussian noise 0.2 % of
//             the diagonal
//   crop25+clutter2x  25 % crop next to twice its points of clutter (the
//             edge of the envelope)
// plus never-escrowed: held-out scene pieces and unseen generated shapes,
// cropped to 50 %.
//
// The suspects' sample is half real assets (all of them when fewer), half
// generated. Times are wall times of Rank with the index's default threads
// (all cores).
//
//   build/bench/identify_bench --assets 1000 --suspects 200 --out identify.md
//
// --end-to-end instead makes each suspect from the marked copy of its asset
// and runs Identify as the server does (rank, then the watermark tests of
// the candidates side by side on the cores, the full search for the best 2
// ranked or --full-search N, Sidak over two tests per asset):
// top-1 after the tests, share decided present, false matches, time per
// identify (IdentifyEndToEnd). Assets are embedded with a fixed nonce each and
// escrowed with their registration features and own-surface reference, as
// Embed keeps them, so every run tests the same suspects.
//   (--verbose prints the ranking, every test and every miss; --diagnose
//   also the share of a miss's descriptors whose nearest descriptor is the
//   true asset's; the other flags override AssetIndexOptions /
//   SignatureOptions defaults: --help)
#include <sys/resource.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <list>
#include <map>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "base/parallel.h"
#include "core/extract/detection.h"
#include "core/extract/global_registration.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/pca.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"
#include "core/identify/asset_index.h"
#include "core/identify/asset_signature.h"
#include "core/identify/describe.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = 3.14159265358979323846;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

struct Asset {
  std::string name;
  std::string family;  // mug, rs1, table, model, blob, terrain, assembly
  bool real = false;
  Eigen::MatrixX3d points;
};

Eigen::MatrixX3d Rows(const Eigen::MatrixX3d& p, const std::vector<Eigen::Index>& rows) {
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = p.row(rows[i]);
  return out;
}

Eigen::MatrixX3d Stack(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  Eigen::MatrixX3d out(a.rows() + b.rows(), 3);
  out << a, b;
  return out;
}

// --- assets ---------------------------------------------------------------

// Recursive median splits along the longest axis until a node holds at most
// a random cap in [min_points, max_cap] points (log-uniform).
void Split(const Eigen::MatrixX3d& p, std::vector<Eigen::Index> rows, int min_points, int max_cap,
           std::mt19937& rng, std::vector<std::vector<Eigen::Index>>* out) {
  std::uniform_real_distribution<double> u(std::log(min_points), std::log(max_cap));
  const auto cap = static_cast<size_t>(std::exp(u(rng)));
  if (rows.size() <= cap || rows.size() < 2 * static_cast<size_t>(min_points)) {
    if (rows.size() >= static_cast<size_t>(min_points)) out->push_back(std::move(rows));
    return;
  }
  const Eigen::MatrixX3d sub = Rows(p, rows);
  Eigen::Index axis = 0;
  (sub.colwise().maxCoeff() - sub.colwise().minCoeff()).maxCoeff(&axis);
  const size_t half = rows.size() / 2;
  std::nth_element(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(half), rows.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return p(a, axis) < p(b, axis); });
  std::vector<Eigen::Index> low(rows.begin(), rows.begin() + static_cast<std::ptrdiff_t>(half));
  std::vector<Eigen::Index> high(rows.begin() + static_cast<std::ptrdiff_t>(half), rows.end());
  Split(p, std::move(low), min_points, max_cap, rng, out);
  Split(p, std::move(high), min_points, max_cap, rng, out);
}

// Third / first PCA spread: 0 for a plane.
double Flatness(const Eigen::MatrixX3d& p) {
  const PcaFrame f = ComputePcaFrame(p);
  return std::sqrt(std::max(0.0, f.eigenvalues(2)) / f.eigenvalues(0));
}

void AddNoise(Eigen::MatrixX3d* p, double sigma, std::mt19937& rng) {
  std::normal_distribution<double> n(0, sigma);
  for (Eigen::Index i = 0; i < p->rows(); ++i)
    for (int c = 0; c < 3; ++c) (*p)(i, c) += n(rng);
}

// A height field of random Gaussian bumps over a random rectangle.
Eigen::MatrixX3d Terrain(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  const double lx = 1, ly = 0.5 + 0.5 * u(rng);
  struct Bump {
    double x, y, w, h;
  };
  std::vector<Bump> bumps(3 + rng() % 6);
  for (Bump& b : bumps) b = {u(rng) * lx, u(rng) * ly, 0.05 + 0.2 * u(rng), (u(rng) - 0.3) * 0.3};
  const double slope = 0.2 * (u(rng) - 0.5);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    const double x = u(rng) * lx, y = u(rng) * ly;
    double z = slope * x;
    for (const Bump& b : bumps)
      z += b.h * std::exp(-((x - b.x) * (x - b.x) + (y - b.y) * (y - b.y)) / (2 * b.w * b.w));
    p.row(i) << x, y, z;
  }
  return p;
}

// Boxes, cylinders and spheres standing on a ground patch, sampled by area.
Eigen::MatrixX3d Assembly(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  struct Part {
    int kind;  // 0 box, 1 cylinder, 2 sphere
    Eigen::Vector3d center, size;
    double angle, area;
  };
  std::vector<Part> parts(2 + rng() % 4);
  double total = 1.0;  // the ground: 1 x 1
  for (Part& q : parts) {
    q.kind = static_cast<int>(rng() % 3);
    q.size = Eigen::Vector3d(0.08 + 0.2 * u(rng), 0.08 + 0.2 * u(rng), 0.08 + 0.3 * u(rng));
    q.angle = u(rng) * kPi;
    q.center = Eigen::Vector3d(0.15 + 0.7 * u(rng), 0.15 + 0.7 * u(rng), 0);
    const Eigen::Vector3d& s = q.size;
    q.area = q.kind == 0   ? 2 * (s.x() * s.y() + s.x() * s.z() + s.y() * s.z())
             : q.kind == 1 ? 2 * kPi * s.x() * s.z() + kPi * s.x() * s.x()
                           : 4 * kPi * s.x() * s.x();
    total += q.area;
  }
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    double pick = u(rng) * total;
    Eigen::Vector3d x;
    if (pick < 1.0) {
      x = Eigen::Vector3d(u(rng), u(rng), 0);
    } else {
      pick -= 1.0;
      size_t k = 0;
      while (k + 1 < parts.size() && pick > parts[k].area) pick -= parts[k++].area;
      const Part& q = parts[k];
      const Eigen::Vector3d& s = q.size;
      if (q.kind == 0) {
        // A random face, weighted by area, then a point on it.
        const double axy = s.x() * s.y(), axz = s.x() * s.z(), ayz = s.y() * s.z();
        const double f = u(rng) * (axy + axz + ayz);
        const double sign = u(rng) < 0.5 ? -0.5 : 0.5;
        const double a = u(rng) - 0.5, b = u(rng) - 0.5;
        if (f < axy) {
          x = Eigen::Vector3d(a * s.x(), b * s.y(), sign * s.z());
        } else if (f < axy + axz) {
          x = Eigen::Vector3d(a * s.x(), sign * s.y(), b * s.z());
        } else {
          x = Eigen::Vector3d(sign * s.x(), a * s.y(), b * s.z());
        }
        x.z() += 0.5 * s.z();
      } else if (q.kind == 1) {
        const double t = u(rng) * 2 * kPi;
        if (u(rng) * (2 * s.z() + s.x()) < 2 * s.z()) {
          x = Eigen::Vector3d(s.x() * std::cos(t), s.x() * std::sin(t), u(rng) * 2 * s.z());
        } else {
          const double r = s.x() * std::sqrt(u(rng));
          x = Eigen::Vector3d(r * std::cos(t), r * std::sin(t), 2 * s.z());
        }
      } else {
        std::normal_distribution<double> nd(0, 1);
        x = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized() * s.x();
        x.z() += s.x();
      }
      x = Eigen::AngleAxisd(q.angle, Eigen::Vector3d::UnitZ()) * x + q.center;
    }
    p.row(i) = x.transpose();
  }
  return p;
}

Eigen::MatrixX3d Generated(int family, int n, unsigned seed) {
  Eigen::MatrixX3d p = family == 0   ? testing::BumpyBlob(n, seed)
                       : family == 1 ? Terrain(n, seed)
                                     : Assembly(n, seed);
  std::mt19937 rng(seed * 7 + 1);
  AddNoise(&p, 0.0005 * ComputeBoundingBox(p).Diagonal(), rng);
  return p;
}

const char* kFamilies[] = {"blob", "terrain", "assembly"};

// --- attacks --------------------------------------------------------------

Eigen::Vector3d RandomDirection(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

// Keeps the `keep` share of the points furthest along a random direction.
Eigen::MatrixX3d Crop(const Eigen::MatrixX3d& p, double keep, std::mt19937& rng) {
  const Eigen::VectorXd h = p * RandomDirection(rng);
  std::vector<Eigen::Index> order(static_cast<size_t>(p.rows()));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](Eigen::Index a, Eigen::Index b) { return h(a) > h(b); });
  order.resize(static_cast<size_t>(keep * static_cast<double>(p.rows())));
  std::sort(order.begin(), order.end());
  return Rows(p, order);
}

Eigen::MatrixX3d Thin(const Eigen::MatrixX3d& p, double keep, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    if (u(rng) < keep) rows.push_back(i);
  return Rows(p, rows);
}

// The points visible from a random direction: a depth buffer on a grid of
// 2 spacings, keeping points within 3 spacings of the nearest in their cell.
Eigen::MatrixX3d SingleView(const Eigen::MatrixX3d& p, std::mt19937& rng) {
  const KdTree tree = std::move(KdTree::Build(p)).value();
  const double spacing = MedianSpacing(tree);
  const Eigen::Vector3d v = RandomDirection(rng);
  const Eigen::Vector3d a = v.unitOrthogonal(), b = v.cross(a);
  const double cell = 2 * spacing;
  std::map<std::pair<long, long>, double> nearest;
  std::vector<std::pair<long, long>> key(static_cast<size_t>(p.rows()));
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const Eigen::Vector3d x = p.row(i).transpose();
    key[static_cast<size_t>(i)] = {std::lround(x.dot(a) / cell), std::lround(x.dot(b) / cell)};
    auto [it, inserted] = nearest.emplace(key[static_cast<size_t>(i)], x.dot(v));
    if (!inserted) it->second = std::min(it->second, x.dot(v));
  }
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    if (p.row(i).dot(v) <= nearest[key[static_cast<size_t>(i)]] + 3 * spacing) rows.push_back(i);
  }
  return Rows(p, rows);
}

// `object` with `factor` times its points of `clutter` (rescaled to the
// object's diagonal) placed beside it.
Eigen::MatrixX3d AddClutter(const Eigen::MatrixX3d& object, const Eigen::MatrixX3d& clutter,
                            double factor, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const double d_obj = ComputeBoundingBox(object).Diagonal();
  const double d_clu = ComputeBoundingBox(clutter).Diagonal();
  const auto want = static_cast<Eigen::Index>(factor * static_cast<double>(object.rows()));
  const Eigen::MatrixX3d c = StrideSample(clutter, want);  // the caller gives enough
  const double s = factor * d_obj / d_clu * (0.8 + 0.4 * u(rng)) / std::sqrt(factor);
  const Eigen::RowVector3d from = c.colwise().mean();
  const Eigen::Quaterniond q(Eigen::AngleAxisd(2 * kPi * u(rng), RandomDirection(rng)));
  const Eigen::RowVector3d to =
      object.colwise().mean() + (0.6 + 0.3 * u(rng)) * d_obj * RandomDirection(rng).transpose();
  Eigen::MatrixX3d moved =
      ((c.rowwise() - from) * s * q.toRotationMatrix().transpose()).rowwise() + to;
  return Stack(object, moved);
}

Eigen::MatrixX3d Similar(const Eigen::MatrixX3d& p, std::mt19937& rng) {
  const AffineTransform t = testing::RandomSimilarity(rng, 0.5, 2);
  return t.Apply(p);
}

const std::vector<std::string> kClasses = {"crop50", "clutter1x", "view", "thin+noise",
                                           "crop25+clutter2x"};

Eigen::MatrixX3d MakeSuspect(const std::string& cls, const Eigen::MatrixX3d& asset,
                             const Eigen::MatrixX3d& clutter, std::mt19937& rng) {
  Eigen::MatrixX3d p;
  if (cls == "crop50") {
    p = Crop(asset, 0.5, rng);
  } else if (cls == "clutter1x") {
    p = AddClutter(asset, clutter, 1, rng);
  } else if (cls == "view") {
    p = SingleView(asset, rng);
  } else if (cls == "thin+noise") {
    p = Thin(asset, 0.5, rng);
    AddNoise(&p, 0.002 * ComputeBoundingBox(asset).Diagonal(), rng);
  } else {
    p = AddClutter(Crop(asset, 0.25, rng), clutter, 2, rng);
  }
  return Similar(p, rng);
}

// The suspect of class `cls` for asset `asset` (its points, or its marked
// copy's): clutter with at least the points it must give (no repeated
// points), chosen by a seed of (seed, asset, class), so that the ranking and
// the end-to-end runs see the same suspects.
Eigen::MatrixX3d ClassSuspect(unsigned seed, size_t asset, const Eigen::MatrixX3d& points,
                              const std::string& cls,
                              const std::vector<Eigen::MatrixX3d>& clutter) {
  std::mt19937 srng(static_cast<unsigned>(seed * 1000003u + asset * 131u + cls.size()));
  const Eigen::Index want = cls == "clutter1x"          ? points.rows()
                            : cls == "crop25+clutter2x" ? points.rows() / 2
                                                        : 0;
  std::vector<size_t> fit;
  for (size_t k = 0; k < clutter.size(); ++k)
    if (clutter[k].rows() >= want) fit.push_back(k);
  const Eigen::MatrixX3d c = fit.empty()
                                 ? Generated(static_cast<int>(srng() % 3), static_cast<int>(want),
                                             3000000 + static_cast<unsigned>(asset))
                                 : clutter[fit[srng() % fit.size()]];
  return MakeSuspect(cls, points, c, srng);
}

// The k-th never-escrowed suspect: a held-out piece (even k) or an unseen
// generated shape, cropped to half and moved; `name` receives its source.
Eigen::MatrixX3d NeverEscrowedSuspect(unsigned seed, int k, const std::vector<Asset>& held_out,
                                      std::string* name) {
  std::mt19937 srng(static_cast<unsigned>(seed * 7919u + static_cast<unsigned>(k)));
  Eigen::MatrixX3d source;
  if (k % 2 == 0 && !held_out.empty()) {
    const Asset& h = held_out[static_cast<size_t>(k / 2) % held_out.size()];
    source = h.points;
    *name = h.name;
  } else {
    source = Generated(k % 3, 3000 + static_cast<int>(srng() % 20000),
                       1000000 + static_cast<unsigned>(k));
    *name = std::string(kFamilies[k % 3]) + "-unseen" + std::to_string(k);
  }
  return Similar(Crop(source, 0.5, srng), srng);
}

// --- statistics -----------------------------------------------------------

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::min<double>(static_cast<double>(v.size()) - 1,
                                                std::floor(q * static_cast<double>(v.size()))))];
}

struct Tally {
  int suspects = 0, top1 = 0, top5 = 0, errors = 0, exhausted = 0;
  std::vector<double> times, true_scores, wrong_scores;
  void Add(const Tally& o) {
    suspects += o.suspects;
    top1 += o.top1;
    top5 += o.top5;
    errors += o.errors;
    exhausted += o.exhausted;
    times.insert(times.end(), o.times.begin(), o.times.end());
    true_scores.insert(true_scores.end(), o.true_scores.begin(), o.true_scores.end());
    wrong_scores.insert(wrong_scores.end(), o.wrong_scores.begin(), o.wrong_scores.end());
  }
};

std::string Percent(int a, int b) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", b > 0 ? 100.0 * a / b : 0.0);
  return buf;
}

std::string Fixed(double v, int digits = 2) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

long PeakRssKb() {
  struct rusage u {};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// Diagnosis of a miss: per suspect level near the true asset's, the share of
// query descriptors whose nearest descriptor (brute force) is the true
// asset's, and passes a 0.9 ratio test against every other asset (plain FPFH
// distances, not the index's Hellinger ones: a rough guide only).
void Diagnose(const Eigen::MatrixX3d& suspect, size_t truth,
              const std::vector<AssetSignature>& sigs) {
  const KdTree tree = std::move(KdTree::Build(suspect)).value();
  const double spacing = MedianSpacing(tree);
  const AssetSignature& t = sigs[truth];
  std::fprintf(stderr, "  true level %d (voxel/spacing %.2f, %d voxels); suspect spacing %.4g\n",
               t.level, LevelRatio(t.level), t.downsampled_points, spacing);
  for (int j = t.level - 2; j <= t.level + 2; ++j) {
    Result<Description> r = DescribeAtVoxel(suspect, spacing * LevelRatio(j), {}, 150, "suspect");
    if (!r.ok()) continue;
    int first = 0, ratio = 0;
    for (Eigen::Index q = 0; q < r->descriptors.rows(); ++q) {
      float best_true = 1e30f, best_other = 1e30f;
      for (size_t a = 0; a < sigs.size(); ++a) {
        if (sigs[a].descriptors.rows() == 0) continue;
        const float m = (sigs[a].descriptors.rowwise() - r->descriptors.row(q))
                            .rowwise()
                            .squaredNorm()
                            .minCoeff();
        if (a == truth)
          best_true = m;
        else
          best_other = std::min(best_other, m);
      }
      first += best_true < best_other;
      ratio += best_true < 0.81f * best_other;
    }
    std::fprintf(stderr,
                 "  level %d: %lld voxels, %lld queries: true nearest %d, passes ratio %d\n", j,
                 static_cast<long long>(r->downsampled_points),
                 static_cast<long long>(r->descriptors.rows()), first, ratio);
  }
}

struct Args {
  std::string data = POINTMARK_SHARED_DATA;
  int assets = 1000;
  int suspects = 200;
  int unseen = 100;
  // The server's signature options (its defaults) unless --descriptors,
  // --voxel-fraction or --radius override them, so the bench ranks as shipped.
  SignatureOptions signature;
  AssetIndexOptions index;  // --queries, --checks, --verify override its defaults
  std::string out;
  unsigned seed = 1;
  bool verbose = false;
  bool diagnose = false;
  bool end_to_end = false;
  // Candidates given the full search when no pose is present: the server's
  // 2 (IdentifyService) unless --full-search says otherwise.
  int full_search = 2;
  std::string dump_real;  // --dump-real DIR: write the real assets as PLY and stop
};

// --- end to end: rank, then the watermark test of the candidates ----------

// What the escrow keeps of one embedded asset.
struct Escrowed {
  PointCloud original;
  EmbedResult embedded;
  OriginalFeatures features;
  std::string key;
};

// Embeds assets when first needed (as a suspect's source or as a candidate)
// and keeps the most recent `capacity` (their eigenvector bases are large).
// The outcome is that of embedding every asset up front: an asset that is
// never tested plays no part beyond its signature, which is computed from
// the original as at Embed.
class LazyEscrow {
 public:
  explicit LazyEscrow(const std::vector<Asset>& assets, size_t capacity)
      : assets_(assets), capacity_(capacity) {}
  Result<const Escrowed*> Get(size_t asset) {
    for (auto it = recent_.begin(); it != recent_.end(); ++it) {
      if (it->first != asset) continue;
      recent_.splice(recent_.begin(), recent_, it);
      return &recent_.front().second;
    }
    const Clock::time_point t0 = Clock::now();
    Escrowed e;
    e.original.positions = assets_[asset].points;
    e.key = "identify bench owner key " + std::to_string(asset);
    // A fixed nonce per asset: the marked copies, and so the suspects made
    // from them, are the same in every run.
    EmbedOptions embed_options;
    embed_options.copy_nonce = CopyNonce{};
    for (size_t b = 0; b < sizeof(size_t); ++b)
      (*embed_options.copy_nonce)[b] = static_cast<uint8_t>(asset >> (8 * b));
    PM_ASSIGN_OR_RETURN(e.embedded, Embed(e.original, e.key, WatermarkParams{}, embed_options));
    // As Embed escrows them: with the own-surface reference, which every
    // Verify would otherwise recompute.
    PM_ASSIGN_OR_RETURN(e.features, ComputeEscrowedFeatures(e.original.positions, 0));
    embed_seconds_ += Seconds(t0);
    recent_.emplace_front(asset, std::move(e));
    if (recent_.size() > capacity_) recent_.pop_back();
    return &recent_.front().second;
  }
  double embed_seconds() const { return embed_seconds_; }

 private:
  const std::vector<Asset>& assets_;
  size_t capacity_;
  std::list<std::pair<size_t, Escrowed>> recent_;
  double embed_seconds_ = 0;
};

struct IdentifyOutcome {
  bool present = false;  // some candidate present (corrected p <= 1e-6)
  int64_t best = -1;     // the first present candidate's asset, else rank 1's
  int tested = 0;
  double seconds = 0;  // rank + tests, embedding excluded
  bool error = false;
};

// Identify as the server does it (server/identify_service.h): rank 5, test
// the candidates with a pose by it alone, and only when none is present the
// `full_search` best ranked with the full search (0.5 s of global search
// without a pose);
// each pass tests its candidates side by side, the cores shared among them
// (IdentifyService::TestCandidates); Sidak over two tests per asset of the
// index.
IdentifyOutcome IdentifyEndToEnd(const AssetIndex& index, LazyEscrow& escrow,
                                 const Eigen::MatrixX3d& suspect_points, bool verbose,
                                 int full_search) {
  IdentifyOutcome out;
  double seconds = 0;
  Clock::time_point t0 = Clock::now();
  Result<std::vector<IdentifyCandidate>> ranked = index.Rank(suspect_points, 5);
  seconds += Seconds(t0);
  if (!ranked.ok()) {
    out.error = ranked.status().code() != StatusCode::kFailedPrecondition;
    out.seconds = seconds;
    return out;
  }
  if (!ranked->empty()) out.best = ranked->front().asset_id;
  if (verbose) {
    std::fprintf(stderr, "  ranked:");
    for (const IdentifyCandidate& c : *ranked)
      std::fprintf(stderr, " %lld (%d inliers%s)", static_cast<long long>(c.asset_id), c.inliers,
                   c.fit_points == 0 ? ", no pose" : "");
    std::fprintf(stderr, "\n");
  }
  PointCloud suspect;
  suspect.positions = suspect_points;
  // The candidates are tested side by side, the cores shared among them, as
  // the server's TestCandidates does; their escrows are made first (embedding
  // is not timed).
  const int cores = EffectiveThreads(0, std::numeric_limits<size_t>::max());
  const auto test = [&](const std::vector<size_t>& which, int pass) {
    std::vector<const Escrowed*> escrowed(which.size(), nullptr);
    for (size_t k = 0; k < which.size(); ++k) {
      const IdentifyCandidate& c = (*ranked)[which[k]];
      Result<const Escrowed*> e = escrow.Get(static_cast<size_t>(c.asset_id));
      if (e.ok()) {
        escrowed[k] = *e;
      } else if (verbose) {
        std::fprintf(stderr, "embed %lld: %s\n", static_cast<long long>(c.asset_id),
                     e.status().ToString().c_str());
      }
    }
    const int side_by_side = EffectiveThreads(cores, which.size());
    std::vector<std::optional<Result<VerifyReport>>> reports(which.size());
    std::vector<double> test_seconds(which.size(), 0);
    t0 = Clock::now();
    const Status status = ParallelFor(which.size(), side_by_side, [&](size_t k) -> Status {
      if (escrowed[k] == nullptr) return Status::Ok();
      const IdentifyCandidate& c = (*ranked)[which[k]];
      VerifyOptions vo;
      vo.threads = std::max(1, cores / side_by_side);
      vo.original_features = &escrowed[k]->features;
      if (pass == 0) {
        vo.registration_hint = c.transform;
      } else if (c.fit_points == 0) {
        vo.registration_budget_seconds = 0.5;
      }
      const Clock::time_point began = Clock::now();
      reports[k].emplace(Verify(escrowed[k]->original, escrowed[k]->embedded.record,
                                escrowed[k]->key, suspect, vo));
      test_seconds[k] = Seconds(began);
      return Status::Ok();
    });
    if (verbose)
      std::fprintf(stderr, "  pass %d: %zu tests, %.2f s\n", pass, which.size(), Seconds(t0));
    seconds += Seconds(t0);
    out.error = out.error || !status.ok();
    for (size_t k = 0; k < which.size(); ++k) {
      if (!reports[k]) continue;
      const IdentifyCandidate& c = (*ranked)[which[k]];
      const Result<VerifyReport>& r = *reports[k];
      out.tested += 1;
      if (!r.ok()) {
        out.error = true;
        continue;
      }
      const CorrectedPValue p =
          SidakCorrection(r->p_value, r->log10_p_value, 2 * static_cast<int64_t>(index.size()));
      if (verbose)
        std::fprintf(stderr,
                     "  test asset %lld pass %d: log10 p %.1f, %s, overlap %.2f, %.2f s%s\n",
                     static_cast<long long>(c.asset_id), pass, r->log10_p_value,
                     r->registration.c_str(), r->registration_overlap, test_seconds[k],
                     r->registration_budget_exhausted ? ", budget hit" : "");
      if (p.p_value <= 1e-6 && !out.present) {
        out.present = true;
        out.best = c.asset_id;
      }
    }
  };
  // Pass 0: the candidates with a pose, by it alone; pass 1 (none present):
  // the best ranked, with the full search.
  std::vector<size_t> posed, searched;
  for (size_t i = 0; i < ranked->size(); ++i) {
    if (static_cast<int>(i) < full_search) searched.push_back(i);
    if ((*ranked)[i].fit_points > 0) posed.push_back(i);
  }
  test(posed, 0);
  if (!out.present) test(searched, 1);
  out.seconds = seconds;
  return out;
}

struct EndToEndTally {
  int suspects = 0, present_true = 0, present_wrong = 0, top1 = 0, errors = 0, tested = 0;
  std::vector<double> times;
};

std::string EndToEnd(const Args& args, const std::vector<Asset>& assets, const AssetIndex& index,
                     const std::vector<size_t>& sample,
                     const std::vector<Eigen::MatrixX3d>& clutter,
                     const std::vector<Asset>& held_out) {
  LazyEscrow escrow(assets, 48);
  std::map<std::string, EndToEndTally> tallies;
  const Clock::time_point begin = Clock::now();
  int done = 0;
  for (size_t s : sample) {
    const Asset& a = assets[s];
    Result<const Escrowed*> source = escrow.Get(s);
    for (const std::string& cls : kClasses) {
      EndToEndTally& t = tallies[cls];
      t.suspects += 1;
      if (!source.ok()) {
        t.errors += 1;
        continue;
      }
      // The same suspects as the ranking run, made from the marked copy.
      const Eigen::MatrixX3d suspect =
          ClassSuspect(args.seed, s, (*source)->embedded.marked.positions, cls, clutter);
      const IdentifyOutcome o =
          IdentifyEndToEnd(index, escrow, suspect, args.verbose, args.full_search);
      t.times.push_back(o.seconds);
      t.tested += o.tested;
      t.errors += o.error;
      const bool right = o.best == static_cast<int64_t>(s);
      t.top1 += right;
      t.present_true += o.present && right;
      t.present_wrong += o.present && !right;
      if (args.verbose && !(o.present && right))
        std::fprintf(stderr, "E2E MISS %s (asset %zu) %s: present %d best %lld tested %d %.2f s\n",
                     a.name.c_str(), s, cls.c_str(), o.present, static_cast<long long>(o.best),
                     o.tested, o.seconds);
    }
    if (++done % 5 == 0)
      std::fprintf(stderr, "end to end: %d / %zu assets' suspects, %.0f s\n", done, sample.size(),
                   Seconds(begin));
  }
  // Never escrowed: held-out pieces and unseen generated shapes, cropped to half.
  EndToEndTally& unseen = tallies["never escrowed"];
  for (int k = 0; k < args.unseen; ++k) {
    std::string name;
    const IdentifyOutcome o =
        IdentifyEndToEnd(index, escrow, NeverEscrowedSuspect(args.seed, k, held_out, &name),
                         args.verbose, args.full_search);
    unseen.suspects += 1;
    unseen.times.push_back(o.seconds);
    unseen.tested += o.tested;
    unseen.errors += o.error;
    unseen.present_wrong += o.present;
  }
  std::ostringstream md;
  md << "| suspects | n | top-1 after tests | present, true source | present, wrong asset | "
        "candidates tested (mean) | median s | p95 s | max s |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  EndToEndTally all;
  const auto row = [&](const std::string& name, const EndToEndTally& t) {
    md << "| " << name << " | " << t.suspects << " | "
       << (name == "never escrowed" ? std::string("-") : Percent(t.top1, t.suspects)) << " | "
       << (name == "never escrowed" ? std::string("-") : Percent(t.present_true, t.suspects))
       << " | " << t.present_wrong << " | "
       << Fixed(static_cast<double>(t.tested) / std::max(1, t.suspects), 1) << " | "
       << Fixed(Quantile(t.times, 0.5)) << " | " << Fixed(Quantile(t.times, 0.95)) << " | "
       << Fixed(Quantile(t.times, 1.0)) << " |\n";
  };
  for (const std::string& cls : kClasses) {
    const EndToEndTally& t = tallies[cls];
    row(cls, t);
    all.suspects += t.suspects;
    all.top1 += t.top1;
    all.present_true += t.present_true;
    all.present_wrong += t.present_wrong;
    all.tested += t.tested;
    all.errors += t.errors;
    all.times.insert(all.times.end(), t.times.begin(), t.times.end());
  }
  row("**all escrowed**", all);
  row("never escrowed", unseen);
  md << "\nErrors: " << all.errors + unseen.errors
     << ". Embedding (excluded from the times): " << Fixed(escrow.embed_seconds(), 0)
     << " s. Index: " << index.size() << " assets.\n";
  return md.str();
}

int Run(const Args& args) {
  const Clock::time_point begin = Clock::now();
  std::mt19937 rng(args.seed);
  std::vector<Asset> assets, held_out;

  // Real pieces.
  int flat = 0;
  for (const char* scene : {"mug_scene_color.ply", "rs1_scene.ply", "table_scene_lms400.ply"}) {
    Result<CloudFile> file = ReadCloudFile(args.data + "/" + scene);
    if (!file.ok()) {
      std::fprintf(stderr, "cannot read %s: %s\n", scene, file.status().ToString().c_str());
      return 3;
    }
    const Eigen::MatrixX3d& p = file->cloud().positions;
    Eigen::Index axis = 0;
    (p.colwise().maxCoeff() - p.colwise().minCoeff()).maxCoeff(&axis);
    std::vector<double> along(p.col(axis).data(), p.col(axis).data() + p.rows());
    std::vector<double> sorted = along;
    std::sort(sorted.begin(), sorted.end());
    const double cut = sorted[static_cast<size_t>(0.85 * static_cast<double>(sorted.size()))];
    std::vector<Eigen::Index> in, out;
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      (along[static_cast<size_t>(i)] < cut ? in : out).push_back(i);
    const std::string family = std::string(scene).substr(0, std::string(scene).find('_'));
    for (int part = 0; part < 2; ++part) {
      std::vector<std::vector<Eigen::Index>> pieces;
      Split(p, part == 0 ? in : out, 3000, 12000, rng, &pieces);
      for (size_t k = 0; k < pieces.size(); ++k) {
        Asset a;
        a.family = family;
        a.real = true;
        a.name = family + (part == 0 ? "/piece" : "/heldout") + std::to_string(k);
        a.points = Rows(p, pieces[k]);
        // A piece that is nearly a plane (floor, table top, wall) cannot be
        // told from another by shape.
        if (Flatness(a.points) < 0.05) {
          ++flat;
          continue;
        }
        (part == 0 ? assets : held_out).push_back(std::move(a));
      }
    }
  }
  for (const char* model : {"bunny.ply", "parasaurolophus.ply"}) {
    Result<CloudFile> file = ReadCloudFile(args.data + "/" + model);
    if (!file.ok()) {
      std::fprintf(stderr, "cannot read %s: %s\n", model, file.status().ToString().c_str());
      return 3;
    }
    Asset a;
    a.family = "model";
    a.real = true;
    a.name = model;
    a.points = file->cloud().positions;
    assets.push_back(std::move(a));
  }
  const int real_assets = static_cast<int>(assets.size());
  if (!args.dump_real.empty()) {  // for a closer look in the lab
    for (const Asset& a : assets) {
      std::string file = a.name;
      std::replace(file.begin(), file.end(), '/', '_');
      PointCloud cloud;
      cloud.positions = a.points;
      Result<std::string> bytes = SerializeNewCloud(cloud, CloudFormat::kPly);
      Status st = bytes.ok() ? WriteStringToFile(args.dump_real + "/" + file + ".ply", *bytes)
                             : bytes.status();
      if (!st.ok()) {
        std::fprintf(stderr, "%s\n", st.ToString().c_str());
        return 3;
      }
    }
    std::fprintf(stderr, "wrote %d real assets to %s\n", real_assets, args.dump_real.c_str());
    return 0;
  }
  // Generated shapes up to --assets; seeds above 1e6 are kept for unseen ones.
  std::uniform_real_distribution<double> log_n(std::log(3000), std::log(30000));
  for (int k = 0; static_cast<int>(assets.size()) < args.assets; ++k) {
    Asset a;
    a.family = kFamilies[k % 3];
    a.name = a.family + std::to_string(k);
    a.points =
        Generated(k % 3, static_cast<int>(std::exp(log_n(rng))), 1000 + static_cast<unsigned>(k));
    assets.push_back(std::move(a));
  }
  std::fprintf(
      stderr,
      "%zu assets (%d real: scene pieces and models, %d flat pieces dropped), %zu held out\n",
      assets.size(), real_assets, flat, held_out.size());

  // Signatures (one thread each, both cores busy) and the index.
  SignatureOptions so = args.signature;
  so.threads = 1;
  std::vector<AssetSignature> signatures(assets.size());
  std::vector<std::string> failures(assets.size());
  Clock::time_point t0 = Clock::now();
  Status st = ParallelFor(assets.size(), 0, [&](size_t i) -> Status {
    Result<AssetSignature> s = ComputeAssetSignature(assets[i].points, so);
    if (!s.ok()) {
      failures[i] = s.status().ToString();
      return Status::Ok();
    }
    signatures[i] = std::move(s).value();
    return Status::Ok();
  });
  if (!st.ok()) return 4;
  const double signature_seconds = Seconds(t0);
  size_t signature_bytes = 0;
  std::map<int, int> per_level;
  for (size_t i = 0; i < assets.size(); ++i) {
    if (!failures[i].empty()) {
      std::fprintf(stderr, "signature of %s failed: %s\n", assets[i].name.c_str(),
                   failures[i].c_str());
      continue;
    }
    signature_bytes += SerializeSignature(signatures[i])->size();
    per_level[signatures[i].level] += 1;
  }
  AssetIndexOptions io = args.index;
  io.signature = so;
  io.signature.threads = 0;
  AssetIndex index = std::move(AssetIndex::Create(io)).value();
  const long rss_before = PeakRssKb();
  t0 = Clock::now();
  for (size_t i = 0; i < assets.size(); ++i) {
    if (!failures[i].empty()) continue;
    Status s = index.Add(static_cast<int64_t>(i), signatures[i]);
    if (!s.ok()) {
      std::fprintf(stderr, "add %s: %s\n", assets[i].name.c_str(), s.ToString().c_str());
      return 4;
    }
  }
  const double add_seconds = Seconds(t0);
  std::string levels;
  for (const auto& [level, count] : per_level)
    levels += " " + std::to_string(level) + ":" + std::to_string(count);
  std::fprintf(stderr, "signatures %.1f s, index add %.2f s, %.1f MB, levels%s\n",
               signature_seconds, add_seconds, index.memory_bytes() / 1e6, levels.c_str());

  // Suspects of indexed assets: a sample spread over real and generated.
  std::vector<size_t> sample;
  {
    std::vector<size_t> real, gen;
    for (size_t i = 0; i < assets.size(); ++i)
      if (failures[i].empty()) (assets[i].real ? real : gen).push_back(i);
    std::shuffle(real.begin(), real.end(), rng);
    std::shuffle(gen.begin(), gen.end(), rng);
    const size_t want_real = std::min(real.size(), static_cast<size_t>(args.suspects) / 2);
    sample.assign(real.begin(), real.begin() + static_cast<std::ptrdiff_t>(want_real));
    for (size_t i = 0; sample.size() < static_cast<size_t>(args.suspects) && i < gen.size(); ++i)
      sample.push_back(gen[i]);
  }
  // Clutter sources: held-out pieces (never indexed) and unseen generated shapes.
  std::vector<Eigen::MatrixX3d> clutter;
  for (const Asset& h : held_out) clutter.push_back(h.points);
  for (int k = 0; k < 30; ++k)
    clutter.push_back(Generated(k % 3, 8000, 2000000 + static_cast<unsigned>(k)));

  if (args.end_to_end) {
    const std::string md = EndToEnd(args, assets, index, sample, clutter, held_out);
    std::printf("%s", md.c_str());
    if (!args.out.empty()) std::ofstream(args.out) << md;
    return 0;
  }

  std::map<std::string, Tally> tallies;  // "class|real" -> tally
  int done = 0;
  for (size_t s : sample) {
    const Asset& a = assets[s];
    for (const std::string& cls : kClasses) {
      const Eigen::MatrixX3d suspect = ClassSuspect(args.seed, s, a.points, cls, clutter);
      RankStats rs;
      t0 = Clock::now();
      Result<std::vector<IdentifyCandidate>> r =
          index.Rank(suspect, args.diagnose ? 100000 : 5, {}, &rs);
      const double seconds = Seconds(t0);
      if (args.diagnose && r.ok()) {
        // Where the truth stands by shortlist score alone.
        std::vector<IdentifyCandidate> by_votes = *r;
        std::sort(by_votes.begin(), by_votes.end(),
                  [](const IdentifyCandidate& x, const IdentifyCandidate& y) {
                    return x.votes > y.votes;
                  });
        int vote_rank = -1;
        for (size_t k = 0; k < by_votes.size(); ++k)
          if (by_votes[k].asset_id == static_cast<int64_t>(s)) vote_rank = static_cast<int>(k);
        int final_rank = -1, true_inliers = -1;
        for (size_t k = 0; k < r->size(); ++k)
          if ((*r)[k].asset_id == static_cast<int64_t>(s)) {
            final_rank = static_cast<int>(k);
            true_inliers = (*r)[k].inliers;
          }
        std::fprintf(stderr, "VOTERANK %s %s %d final %d true_inliers %d best %d\n", a.name.c_str(),
                     cls.c_str(), vote_rank, final_rank, true_inliers,
                     r->empty() ? 0 : r->front().inliers);
        if (r->size() > 5) r->resize(5);
      }
      Tally& t = tallies[cls + (a.real ? "|real" : "|generated")];
      t.suspects += 1;
      t.times.push_back(seconds);
      if (!r.ok()) {
        t.errors += 1;
        if (args.verbose)
          std::fprintf(stderr, "%s %s: %s\n", a.name.c_str(), cls.c_str(),
                       r.status().ToString().c_str());
        continue;
      }
      if (rs.budget_exhausted) t.exhausted += 1;
      int rank = -1;
      for (size_t k = 0; k < r->size(); ++k)
        if ((*r)[k].asset_id == static_cast<int64_t>(s)) rank = static_cast<int>(k);
      if (rank == 0) t.top1 += 1;
      if (rank >= 0) t.top5 += 1;
      if (rank >= 0) t.true_scores.push_back((*r)[static_cast<size_t>(rank)].score);
      for (size_t k = 0; k < r->size(); ++k) {
        if (static_cast<int>(k) != rank) {
          t.wrong_scores.push_back((*r)[k].score);
          break;
        }
      }
      if (args.verbose && rank != 0) {
        std::fprintf(stderr,
                     "MISS %s (%s, %lld pts) %s: rank %d, %zu pts, levels %d/%d, %d queries, %.2f "
                     "s (%.2f %.2f %.2f);",
                     a.name.c_str(), a.family.c_str(), static_cast<long long>(a.points.rows()),
                     cls.c_str(), rank, static_cast<size_t>(suspect.rows()), rs.levels_described,
                     rs.levels_described + rs.levels_skipped, rs.queries, seconds,
                     rs.describe_seconds, rs.search_seconds, rs.verify_seconds);
        for (const IdentifyCandidate& cand : *r)
          std::fprintf(stderr, " [%s in %d v %.1f o %d]",
                       assets[static_cast<size_t>(cand.asset_id)].name.c_str(), cand.inliers,
                       cand.votes, cand.level_offset);
        std::fprintf(stderr, "\n");
        if (args.diagnose) Diagnose(suspect, s, signatures);
      }
    }
    if (++done % 20 == 0)
      std::fprintf(stderr, "%d / %zu assets' suspects, %.0f s\n", done, sample.size(),
                   Seconds(begin));
  }

  // Never escrowed: held-out pieces and unseen generated shapes, cropped to half.
  std::vector<double> unseen_scores, unseen_times;
  std::vector<std::string> unseen_names;
  for (int k = 0; k < args.unseen; ++k) {
    std::string name;
    const Eigen::MatrixX3d suspect = NeverEscrowedSuspect(args.seed, k, held_out, &name);
    t0 = Clock::now();
    Result<std::vector<IdentifyCandidate>> r = index.Rank(suspect, 5);
    unseen_times.push_back(Seconds(t0));
    const double best = r.ok() && !r->empty() ? r->front().score : 0;
    unseen_scores.push_back(best);
    unseen_names.push_back(name);
  }

  // Report.
  std::ostringstream md;
  Tally all;
  md << "| suspects | assets | n | top-1 | top-5 | median s | p95 s | max s | true score median | "
        "best wrong score median / max |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const std::string& cls : kClasses) {
    for (const char* kind : {"real", "generated"}) {
      auto it = tallies.find(cls + "|" + kind);
      if (it == tallies.end()) continue;
      const Tally& t = it->second;
      all.Add(t);
      md << "| " << cls << " | " << kind << " | " << t.suspects << " | "
         << Percent(t.top1, t.suspects) << " | " << Percent(t.top5, t.suspects) << " | "
         << Fixed(Quantile(t.times, 0.5)) << " | " << Fixed(Quantile(t.times, 0.95)) << " | "
         << Fixed(Quantile(t.times, 1.0)) << " | " << Fixed(Quantile(t.true_scores, 0.5), 0)
         << " | " << Fixed(Quantile(t.wrong_scores, 0.5), 0) << " / "
         << Fixed(Quantile(t.wrong_scores, 1.0), 0) << " |\n";
    }
  }
  md << "| **all** | | " << all.suspects << " | " << Percent(all.top1, all.suspects) << " | "
     << Percent(all.top5, all.suspects) << " | " << Fixed(Quantile(all.times, 0.5)) << " | "
     << Fixed(Quantile(all.times, 0.95)) << " | " << Fixed(Quantile(all.times, 1.0)) << " | "
     << Fixed(Quantile(all.true_scores, 0.5), 0) << " | "
     << Fixed(Quantile(all.wrong_scores, 0.5), 0) << " / "
     << Fixed(Quantile(all.wrong_scores, 1.0), 0) << " |\n\n";
  const double unseen_max = Quantile(unseen_scores, 1.0);
  int above = 0;
  for (double s : all.true_scores) above += s > unseen_max;
  md << "Errors: " << all.errors << ", time budget exhausted: " << all.exhausted << ".\n\n";
  md << "| never escrowed (crop50 + similarity) | n | best score median | p95 | max | median s |\n"
        "|---|---|---|---|---|---|\n| held-out scene pieces and unseen generated shapes | "
     << unseen_scores.size() << " | " << Fixed(Quantile(unseen_scores, 0.5), 0) << " | "
     << Fixed(Quantile(unseen_scores, 0.95), 0) << " | " << Fixed(unseen_max, 0) << " | "
     << Fixed(Quantile(unseen_times, 0.5)) << " |\n\n";
  md << "True sources found in the top 5 scoring above every never-escrowed suspect's best: "
     << Percent(above, static_cast<int>(all.true_scores.size())) << " (" << above << " of "
     << all.true_scores.size() << ").\n\n";
  md << "| index | value |\n|---|---|\n"
     << "| assets | " << index.size() << " (" << real_assets << " real) |\n"
     << "| signatures: compute (2 threads) | " << Fixed(signature_seconds, 1) << " s |\n"
     << "| signatures: serialized | " << Fixed(signature_bytes / 1e6, 1) << " MB ("
     << Fixed(signature_bytes / 1e3 / static_cast<double>(std::max<size_t>(1, index.size())), 0)
     << " KB per asset) |\n"
     << "| index: Add all | " << Fixed(add_seconds, 2) << " s |\n"
     << "| index: memory | " << Fixed(index.memory_bytes() / 1e6, 1) << " MB |\n"
     << "| peak RSS before / after Add | " << rss_before / 1024 << " / " << PeakRssKb() / 1024
     << " MB |\n"
     << "| scale levels (level: assets) |" << levels << " |\n"
     << "| total bench time | " << Fixed(Seconds(begin), 0) << " s |\n";
  std::printf("%s", md.str().c_str());
  if (!args.out.empty()) {
    std::ofstream f(args.out);
    f << md.str();
  }
  if (args.verbose) {
    for (size_t k = 0; k < unseen_scores.size(); ++k)
      if (unseen_scores[k] >= 10)
        std::fprintf(stderr, "unseen %s: %.0f\n", unseen_names[k].c_str(), unseen_scores[k]);
  }
  return 0;
}

}  // namespace
}  // namespace pointmark

int main(int argc, char** argv) {
  pointmark::Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--data") {
      args.data = next();
    } else if (a == "--assets") {
      args.assets = std::stoi(next());
    } else if (a == "--suspects") {
      args.suspects = std::stoi(next());
    } else if (a == "--unseen") {
      args.unseen = std::stoi(next());
    } else if (a == "--descriptors") {
      args.signature.max_descriptors = std::stoi(next());
    } else if (a == "--queries") {
      args.index.max_query_descriptors = std::stoi(next());
    } else if (a == "--checks") {
      args.index.search_checks = std::stoi(next());
    } else if (a == "--verify") {
      args.index.verify_candidates = std::stoi(next());
    } else if (a == "--neighbors") {
      args.index.neighbors = std::stoi(next());
    } else if (a == "--voxel-fraction") {
      args.signature.voxel_fraction = std::stod(next());
    } else if (a == "--radius") {
      args.signature.feature_radius_voxels = std::stod(next());
    } else if (a == "--budget") {
      args.index.time_budget_seconds = std::stod(next());
    } else if (a == "--inlier") {
      args.index.inlier_voxels = std::stod(next());
    } else if (a == "--out") {
      args.out = next();
    } else if (a == "--seed") {
      args.seed = static_cast<unsigned>(std::stoul(next()));
    } else if (a == "--diagnose") {
      args.verbose = args.diagnose = true;
    } else if (a == "--end-to-end") {
      args.end_to_end = true;
    } else if (a == "--full-search") {
      args.full_search = std::stoi(next());
    } else if (a == "--verbose") {
      args.verbose = true;
    } else if (a == "--dump-real") {
      args.dump_real = next();
    } else {
      std::fprintf(
          stderr,
          "usage: identify_bench [--data DIR] [--assets N] [--suspects N] [--unseen N]\n"
          "                      [--descriptors N] [--queries N] [--checks N] [--verify N]\n"
          "                      [--neighbors N] [--inlier V] [--voxel-fraction F] [--radius R]\n"
          "                      [--budget S] [--out FILE.md] [--seed S] [--full-search N]\n"
          "                      [--end-to-end] [--verbose] [--diagnose] [--dump-real DIR]\n");
      return 2;
    }
  }
  return pointmark::Run(args);
}
