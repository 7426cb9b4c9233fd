#include "core/identify/asset_index.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <unordered_map>
#include <utility>

#include "base/parallel.h"
#include "core/extract/global_registration.h"
#include "core/extract/icp.h"
#include "core/geometry/affine_transform.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/point_spacing.h"
#include "core/identify/describe.h"
#include "core/identify/kd_forest.h"

// How Rank works, in the order of the code below; see the header for why.
//
//  Pool. The descriptors of all assets live in one row-major float array,
//  searched in tiers so that Add stays cheap while the index grows: three
//  kd-forests (kd_forest.h) over consecutive rows, `main`, `mid` and
//  `recent`, and a brute-force `tail`. Add appends to the tail; a full tail
//  (kMaxTailRows) is folded into `recent`, a full `recent` (kRecentCap) into
//  `mid`, and `mid` into `main` once it holds a quarter of main's rows. Each
//  row is so rebuilt a bounded number of times per doubling of the pool, and
//  a query never scans more than kMaxTailRows rows by brute force. Removed
//  assets' rows stay until the pool is compacted (when they are half of it)
//  and are skipped by the search. One pool for all scale levels: a suspect
//  descriptor competes with every asset's (the shortlist score compares a
//  match with the background of unrelated assets, and a level holding two
//  assets would have none), and votes only count for assets within
//  `level_offsets` of the level it was computed at.
//
//  Distances. Rows are stored and queried through MapToHellinger (fpfh.h):
//  Euclidean distance then compares histograms as the Hellinger distance
//  does, which lets the small bins that tell shapes apart count (measured in
//  bench/identify_bench.cc: top-1 66.2 -> 70.8 % among 1000 assets).
//  Signatures keep the plain FPFH, so the escrowed bytes do not depend on
//  this choice.
//
//  Search. One result set collects, over the three tiers, the nearest row of
//  each of the `neighbors` nearest distinct live assets; the forests examine
//  about `search_checks` rows each (approximate), the tail all of its rows.

namespace pointmark {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::string_view kStage = "identify";
constexpr int kDims = kFpfhBins;
// Brute-force rows before they are folded into the recent tier, and the
// recent tier's size before it is folded into the middle one.
constexpr size_t kMaxTailRows = 4096;
constexpr size_t kRecentCap = 32768;
// Rows a tier examines per query at least.
constexpr int kMinChecks = 256;
// A RANSAC sample's edge-length ratios (asset / suspect) must agree within
// this relative tolerance.
constexpr double kRatioTolerance = 0.15;
// RANSAC hypotheses per verified level offset that get the dense check.
constexpr size_t kHypotheses = 3;
// Its ICP: few iterations (the RANSAC pose is close when it is right) on the
// better half of the pairs.
constexpr int kFitIterations = 10;
constexpr double kFitTrim = 0.5;
// Suspect queries searched per parallel work unit.
constexpr size_t kQueryBlock = 32;
// Trees per forest and the forests' seed.
constexpr int kTrees = 4;
constexpr uint64_t kForestSeed = 20040601;

// Squared Euclidean distance between two descriptors: four independent
// sums (a single chain of 33 dependent additions is the search's bottleneck).
inline float Distance2(const float* a, const float* b) {
  float s[4] = {0, 0, 0, 0};
  int i = 0;
  for (; i + 4 <= kDims; i += 4) {
    for (int j = 0; j < 4; ++j) {
      const float d = a[i + j] - b[i + j];
      s[j] += d * d;
    }
  }
  for (; i < kDims; ++i) {
    const float d = a[i] - b[i];
    s[0] += d * d;
  }
  return (s[0] + s[1]) + (s[2] + s[3]);
}

constexpr int kMaxNeighbors = 16;

struct Hit {
  int32_t slot = -1;
  uint32_t row = 0;  // row in the pool
  float dist2 = 0;
};

// Nearest row of each of the k nearest distinct live slots, sorted by
// (distance, slot). The result-set interface KdForest::Search expects.
class DistinctSlots {
 public:
  DistinctSlots(int k, const int32_t* row_slot, const uint8_t* live)
      : k_(k), row_slot_(row_slot), live_(live) {}
  int size() const { return count_; }
  bool full() const { return count_ == k_; }
  float worstDist() const {
    return full() ? hits_[static_cast<size_t>(k_ - 1)].dist2 : std::numeric_limits<float>::max();
  }
  void addPoint(float dist2, size_t global_row) {
    const auto row = static_cast<uint32_t>(global_row);
    const int32_t slot = row_slot_[row];
    if (!live_[slot]) return;
    const auto before = [](const Hit& a, const Hit& b) {
      return a.dist2 < b.dist2 || (a.dist2 == b.dist2 && a.slot < b.slot);
    };
    const Hit h{slot, row, dist2};
    int at = -1;
    for (int i = 0; i < count_; ++i) {
      if (hits_[static_cast<size_t>(i)].slot == slot) {
        at = i;
        break;
      }
    }
    if (at >= 0) {
      // A nearer row of a slot already held (ties: the lower row).
      const Hit& old = hits_[static_cast<size_t>(at)];
      if (!(dist2 < old.dist2 || (dist2 == old.dist2 && row < old.row))) return;
    } else {
      if (full() && !before(h, hits_[static_cast<size_t>(k_ - 1)])) return;
      at = full() ? k_ - 1 : count_++;
    }
    hits_[static_cast<size_t>(at)] = h;
    while (at > 0 && before(hits_[static_cast<size_t>(at)], hits_[static_cast<size_t>(at - 1)])) {
      std::swap(hits_[static_cast<size_t>(at)], hits_[static_cast<size_t>(at - 1)]);
      --at;
    }
  }
  const Hit& hit(int i) const { return hits_[static_cast<size_t>(i)]; }

 private:
  int k_;
  int count_ = 0;
  const int32_t* row_slot_;
  const uint8_t* live_;
  std::array<Hit, kMaxNeighbors> hits_;
};

// One asset: what the search and the verification need besides the pool rows.
struct Entry {
  int64_t id = 0;
  int level = 0;
  int32_t downsampled = 0;
  double voxel = 0;
  size_t first_row = 0;  // its descriptors are pool rows [first_row, first_row + rows)
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> positions;  // minus `centroid`
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
};

// The descriptors of all assets (see the comment at the top).
struct Pool {
  std::vector<float> rows;
  std::vector<int32_t> row_slot;   // owner slot of each row
  std::vector<int32_t> row_local;  // row within the owner's signature
  // Tiers over consecutive rows, oldest first: main, mid, recent.
  std::array<KdForest, 3> tiers;
  size_t dead_rows = 0;

  size_t total() const { return row_slot.size(); }
  size_t end_of(size_t tier) const { return tiers[tier].base() + tiers[tier].size(); }
  size_t tail_begin() const { return end_of(2); }

  // Tier `tier` rebuilt over the rows from its base to the end; the later
  // tiers become empty.
  void BuildFrom(size_t tier) {
    const size_t base = tier == 0 ? 0 : end_of(tier - 1);
    for (size_t t = tier; t < tiers.size(); ++t) {
      const size_t count = t == tier ? total() - base : 0;
      tiers[t].Build(rows.data(), kDims, t == tier ? base : total(), count, kTrees,
                     kForestSeed + t);
    }
  }
  void RebuildAll() { BuildFrom(0); }
  // Folds a full tail into the tiers (see the comment at the top).
  void Fold() {
    if (total() - tail_begin() < kMaxTailRows) return;
    const size_t main = tiers[0].size();
    if (total() - end_of(1) < kRecentCap) {
      BuildFrom(2);
    } else if (total() - main < main / 4) {
      BuildFrom(1);
    } else {
      RebuildAll();
    }
  }
  // Drops the rows of dead slots and rebuilds (rows keep their order, so
  // each asset's rows stay contiguous).
  void Compact(const std::vector<uint8_t>& live, std::vector<Entry>* entries) {
    size_t out = 0;
    for (size_t r = 0; r < total(); ++r) {
      if (!live[static_cast<size_t>(row_slot[r])]) continue;
      if (row_local[r] == 0) (*entries)[static_cast<size_t>(row_slot[r])].first_row = out;
      if (out != r) {
        std::copy_n(rows.data() + r * kDims, kDims, rows.data() + out * kDims);
        row_slot[out] = row_slot[r];
        row_local[out] = row_local[r];
      }
      ++out;
    }
    rows.resize(out * kDims);
    rows.shrink_to_fit();
    row_slot.resize(out);
    row_local.resize(out);
    dead_rows = 0;
    RebuildAll();
  }
  // Each tier examines its share of `checks` rows (at least kMinChecks).
  void Search(const float* query, int checks, DistinctSlots* result) const {
    const double indexed = static_cast<double>(std::max<size_t>(1, tail_begin()));
    for (const KdForest& f : tiers) {
      if (f.empty()) continue;
      const int share = static_cast<int>(checks * (static_cast<double>(f.size()) / indexed));
      f.Search(rows.data(), query, std::max(kMinChecks, share), Distance2, result);
    }
    for (size_t r = tail_begin(); r < total(); ++r) {
      const float d = Distance2(query, rows.data() + r * kDims);
      if (d < result->worstDist()) result->addPoint(d, r);
    }
  }
};

// A suspect's description at one level.
struct SuspectLevel {
  int level = 0;
  double voxel = 0;
  Description description;
  bool described = false;
  std::vector<Hit> hits;        // `neighbors` per query
  std::vector<uint8_t> counts;  // hits per query
};

struct Correspondence {
  Eigen::Vector3d suspect;
  Eigen::Vector3d asset;
  bool strong = false;  // a mutual nearest neighbour
};

// Each suspect descriptor's nearest descriptor of one asset (rows
// [first, first + n) of `pool_rows`), exact, by blocked matrix products;
// `strong` when the match is mutual.
std::vector<Correspondence> MatchToAsset(
    const Description& suspect, const float* asset_rows, Eigen::Index n,
    const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& positions) {
  const Eigen::Map<const FpfhMatrix> a(asset_rows, n, kFpfhBins);
  const FpfhMatrix& q = suspect.descriptors;
  const Eigen::MatrixXf d = (-2.0f * (q * a.transpose())).colwise() + q.rowwise().squaredNorm();
  const Eigen::RowVectorXf a_norm = a.rowwise().squaredNorm().transpose();
  std::vector<Eigen::Index> forward(static_cast<size_t>(q.rows())),
      backward(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < q.rows(); ++i)
    (d.row(i) + a_norm).minCoeff(&forward[static_cast<size_t>(i)]);
  for (Eigen::Index j = 0; j < n; ++j) d.col(j).minCoeff(&backward[static_cast<size_t>(j)]);
  std::vector<Correspondence> out(static_cast<size_t>(q.rows()));
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    Correspondence& c = out[static_cast<size_t>(i)];
    const Eigen::Index j = forward[static_cast<size_t>(i)];
    c.suspect = suspect.positions.row(i).transpose();
    c.asset = positions.row(j).transpose().cast<double>();
    c.strong = backward[static_cast<size_t>(j)] == i;
  }
  return out;
}

struct Verification {
  int inliers = 0;
  double scale = 0;
  // The best kHypotheses distinct similarities (suspect -> asset positions),
  // most inliers first; the first is the refitted best.
  std::vector<std::pair<int, AffineTransform>> hypotheses;
};

// Keeps `list` the `max` best (inliers, t) by inliers, dropping a new one
// that maps `probe` within `near2` of a kept one with at least as many.
void KeepHypothesis(int inliers, const AffineTransform& t, const Eigen::Matrix3d& probe,
                    double near2, size_t max, std::vector<std::pair<int, AffineTransform>>* list) {
  const auto same = [&](const AffineTransform& a) {
    for (int k = 0; k < 3; ++k) {
      if ((a.Apply(Eigen::Vector3d(probe.col(k))) - t.Apply(Eigen::Vector3d(probe.col(k))))
              .squaredNorm() > near2)
        return false;
    }
    return true;
  };
  for (auto it = list->begin(); it != list->end(); ++it) {
    if (!same(it->second)) continue;
    if (it->first >= inliers) return;
    list->erase(it);
    break;
  }
  if (list->size() >= max && list->back().first >= inliers) return;
  list->emplace_back(inliers, t);
  std::stable_sort(list->begin(), list->end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  if (list->size() > max) list->resize(max);
}

// Indices of the matches `t` explains (suspect point mapped within
// sqrt(inlier2) of its asset point).
void Explained(const AffineTransform& t, const std::vector<Correspondence>& c, double inlier2,
               std::vector<int>* inliers) {
  inliers->clear();
  for (size_t i = 0; i < c.size(); ++i) {
    if ((t.Apply(c[i].suspect) - c[i].asset).squaredNorm() <= inlier2) {
      inliers->push_back(static_cast<int>(i));
    }
  }
}

// RANSAC over 3-match samples of the mutual matches, scored by the mutual
// matches explained, then refitted on them. Only mutual matches count: a
// flat region of the suspect maps many of its descriptors onto one generic
// descriptor of any asset, and those would agree with a plane-to-plane pose
// of every asset that has a plane.
Verification Verify(const std::vector<Correspondence>& all, double asset_voxel,
                    double suspect_voxel, const AssetIndexOptions& o, uint64_t seed) {
  std::vector<Correspondence> c;
  for (const Correspondence& m : all) {
    if (m.strong) c.push_back(m);
  }
  Verification best;
  if (c.size() < 3) return best;
  const double inlier2 = std::pow(o.inlier_voxels * asset_voxel, 2);
  const double min_edge = 2 * suspect_voxel;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, c.size() - 1);
  AffineTransform best_t;
  std::vector<int> inliers;
  // Three spread suspect points tell two hypotheses apart.
  Eigen::Matrix3d probe;
  for (int k = 0; k < 3; ++k) probe.col(k) = c[(c.size() - 1) * static_cast<size_t>(k) / 2].suspect;
  const double near2 = std::pow(2 * asset_voxel, 2);
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const std::array<size_t, 3> s = {pick(rng), pick(rng), pick(rng)};
    if (s[0] == s[1] || s[0] == s[2] || s[1] == s[2]) continue;
    // Edge-length ratios must agree (a similarity) and lie in the scale range.
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    bool ok = true;
    for (int e = 0; e < 3 && ok; ++e) {
      const Correspondence& p = c[s[static_cast<size_t>(e)]];
      const Correspondence& q = c[s[static_cast<size_t>((e + 1) % 3)]];
      const double es = (p.suspect - q.suspect).norm();
      ok = es > min_edge;
      if (!ok) break;
      const double ratio = (p.asset - q.asset).norm() / es;
      lo = std::min(lo, ratio);
      hi = std::max(hi, ratio);
    }
    if (!ok || lo < o.min_scale || hi > o.max_scale || hi > lo * (1 + kRatioTolerance)) continue;
    Eigen::Matrix3d from, to;
    for (int e = 0; e < 3; ++e) {
      from.col(e) = c[s[static_cast<size_t>(e)]].suspect;
      to.col(e) = c[s[static_cast<size_t>(e)]].asset;
    }
    const AffineTransform t = FitSimilarity(from, to);
    if (!t.linear.allFinite()) continue;
    Explained(t, c, inlier2, &inliers);
    if (inliers.size() >= 3)
      KeepHypothesis(static_cast<int>(inliers.size()), t, probe, near2, kHypotheses,
                     &best.hypotheses);
    if (static_cast<int>(inliers.size()) > best.inliers) {
      best.inliers = static_cast<int>(inliers.size());
      best_t = t;
    }
  }
  if (best.inliers < 3) return {};
  // Refit on the explained matches while that explains more.
  for (int round = 0; round < 2; ++round) {
    Explained(best_t, c, inlier2, &inliers);
    Eigen::Matrix3Xd from(3, static_cast<Eigen::Index>(inliers.size())), to(3, from.cols());
    for (size_t i = 0; i < inliers.size(); ++i) {
      from.col(static_cast<Eigen::Index>(i)) = c[static_cast<size_t>(inliers[i])].suspect;
      to.col(static_cast<Eigen::Index>(i)) = c[static_cast<size_t>(inliers[i])].asset;
    }
    const AffineTransform refit = FitSimilarity(from, to);
    if (!refit.linear.allFinite() || refit.Scale() < o.min_scale || refit.Scale() > o.max_scale)
      break;
    Explained(refit, c, inlier2, &inliers);
    if (static_cast<int>(inliers.size()) < best.inliers) break;
    best.inliers = static_cast<int>(inliers.size());
    best_t = refit;
  }
  best.scale = best_t.Scale();
  best.hypotheses.front() = {best.inliers, best_t};
  return best;
}

// Dense check of a pose: trimmed similarity ICP of the suspect's described
// points onto the asset's, then the number of suspect points within
// `radius` of an asset point. It picks the pose a candidate reports among
// RANSAC's best hypotheses (see IdentifyCandidate::fit_points for why it
// does not rank the candidates).
struct Fit {
  int points = 0;
  AffineTransform transform;
};
Fit DenseFit(const KdTree& asset, const Eigen::MatrixX3d& suspect, const AffineTransform& initial,
             double radius, const AssetIndexOptions& o) {
  IcpOptions icp;
  icp.model = IcpModel::kSimilarity;
  icp.iterations = kFitIterations;
  icp.trim_fraction = kFitTrim;
  Fit fit;
  fit.transform = initial;
  if (suspect.rows() >= 4) {
    Result<IcpResult> r = RefineByIcp(asset, suspect, initial, icp);
    if (r.ok()) {
      const double scale = r->transform.Scale();
      if (scale >= o.min_scale / kScaleSlack && scale <= o.max_scale * kScaleSlack)
        fit.transform = r->transform;
    }
  }
  const Eigen::VectorXd d2 = NearestDistances2(asset, fit.transform.Apply(suspect));
  fit.points = static_cast<int>((d2.array() <= radius * radius).count());
  return fit;
}

uint64_t Mix(uint64_t x) {
  // splitmix64 finaliser: decorrelates the seeds of neighbouring ids.
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace

Status AssetIndexOptions::Validate() const {
  PM_RETURN_IF_ERROR(signature.Validate().WithContext("signature options"));
  if (level_offsets < 0 || level_offsets > 4) {
    return InvalidArgument("level_offsets must be in [0, 4], got " + std::to_string(level_offsets));
  }
  if (max_query_descriptors < 1) {
    return InvalidArgument("max_query_descriptors must be >= 1, got " +
                           std::to_string(max_query_descriptors));
  }
  if (!(max_voxel_excess >= 1)) {
    return InvalidArgument("max_voxel_excess must be >= 1, got " + FormatNumber(max_voxel_excess));
  }
  if (neighbors < 2 || neighbors > kMaxNeighbors) {
    return InvalidArgument("neighbors must be in [2, " + std::to_string(kMaxNeighbors) + "], got " +
                           std::to_string(neighbors));
  }
  if (search_checks < 1) {
    return InvalidArgument("search_checks must be >= 1, got " + std::to_string(search_checks));
  }
  if (verify_candidates < 0 || ransac_iterations < 1) {
    return InvalidArgument("verify_candidates must be >= 0 and ransac_iterations >= 1");
  }
  if (!(inlier_voxels > 0 && std::isfinite(inlier_voxels))) {
    return InvalidArgument("inlier_voxels must be > 0, got " + FormatNumber(inlier_voxels));
  }
  if (!(min_scale > 0 && min_scale <= max_scale && std::isfinite(max_scale))) {
    return InvalidArgument("scale range must satisfy 0 < min_scale <= max_scale, got [" +
                           FormatNumber(min_scale) + ", " + FormatNumber(max_scale) + "]");
  }
  if (!(time_budget_seconds > 0)) {
    return InvalidArgument("time_budget_seconds must be > 0, got " +
                           FormatNumber(time_budget_seconds));
  }
  return Status::Ok();
}

struct AssetIndex::State {
  AssetIndexOptions options;
  std::vector<Entry> entries;  // by slot
  std::vector<uint8_t> live;   // by slot
  std::unordered_map<int64_t, int32_t> slot_of;
  Pool pool;
  // Per scale level: live assets and the largest downsampled count.
  struct Level {
    int assets = 0;
    int32_t max_downsampled = 0;
  };
  std::map<int, Level> levels;

  void RecomputeLevel(int level) {
    Level l;
    for (size_t s = 0; s < entries.size(); ++s) {
      if (!live[s] || entries[s].level != level) continue;
      l.assets += 1;
      l.max_downsampled = std::max(l.max_downsampled, entries[s].downsampled);
    }
    if (l.assets == 0) {
      levels.erase(level);
    } else {
      levels[level] = l;
    }
  }
};

AssetIndex::AssetIndex(std::unique_ptr<State> state) : state_(std::move(state)) {}
AssetIndex::AssetIndex(AssetIndex&&) noexcept = default;
AssetIndex& AssetIndex::operator=(AssetIndex&&) noexcept = default;
AssetIndex::~AssetIndex() = default;

Result<AssetIndex> AssetIndex::Create(const AssetIndexOptions& options) {
  PM_RETURN_IF_ERROR(options.Validate());
  auto state = std::make_unique<State>();
  state->options = options;
  return AssetIndex(std::move(state));
}

size_t AssetIndex::size() const { return state_->slot_of.size(); }

size_t AssetIndex::memory_bytes() const {
  const Pool& pool = state_->pool;
  size_t bytes = pool.rows.capacity() * sizeof(float) +
                 (pool.row_slot.capacity() + pool.row_local.capacity()) * sizeof(int32_t);
  for (const KdForest& f : pool.tiers) bytes += f.memory_bytes();
  for (const Entry& e : state_->entries)
    bytes += sizeof(Entry) + static_cast<size_t>(e.positions.size()) * sizeof(float);
  return bytes;
}

Status AssetIndex::Add(int64_t asset_id, AssetSignature signature) {
  State& st = *state_;
  if (st.slot_of.count(asset_id)) {
    return AlreadyExists("asset " + std::to_string(asset_id) + " is already in the index");
  }
  PM_RETURN_IF_ERROR(signature.Validate().WithContext("asset " + std::to_string(asset_id)));
  const SignatureOptions& o = st.options.signature;
  if (signature.normal_neighbors != o.normal_neighbors ||
      signature.feature_radius_voxels != o.feature_radius_voxels) {
    return InvalidArgument(
        "asset " + std::to_string(asset_id) + ": signature computed with normal_neighbors " +
        std::to_string(signature.normal_neighbors) + " and radius " +
        FormatNumber(signature.feature_radius_voxels) +
        " voxels, the index describes suspects with " + std::to_string(o.normal_neighbors) +
        " and " + FormatNumber(o.feature_radius_voxels));
  }
  const size_t slot = st.entries.size();
  Pool& pool = st.pool;
  const auto n = static_cast<size_t>(signature.descriptors.rows());
  if (slot >= static_cast<size_t>(std::numeric_limits<int32_t>::max()) ||
      pool.total() + n > std::numeric_limits<uint32_t>::max()) {
    return ResourceExhausted("the index holds too many descriptors to add asset " +
                             std::to_string(asset_id));
  }
  const size_t first_row = pool.total();
  pool.rows.insert(pool.rows.end(), signature.descriptors.data(),
                   signature.descriptors.data() + n * kDims);
  MapToHellinger(pool.rows.data() + first_row * kDims, n);
  pool.row_slot.insert(pool.row_slot.end(), n, static_cast<int32_t>(slot));
  for (size_t i = 0; i < n; ++i) pool.row_local.push_back(static_cast<int32_t>(i));
  State::Level& level = st.levels[signature.level];
  level.assets += 1;
  level.max_downsampled = std::max(level.max_downsampled, signature.downsampled_points);
  Entry e;
  e.id = asset_id;
  e.level = signature.level;
  e.downsampled = signature.downsampled_points;
  e.voxel = signature.voxel;
  e.first_row = first_row;
  e.positions = std::move(signature.positions);
  e.centroid = signature.centroid;
  st.entries.push_back(std::move(e));
  st.live.push_back(1);
  st.slot_of[asset_id] = static_cast<int32_t>(slot);
  pool.Fold();
  return Status::Ok();
}

Status AssetIndex::Remove(int64_t asset_id) {
  State& st = *state_;
  auto it = st.slot_of.find(asset_id);
  if (it == st.slot_of.end()) {
    return NotFound("asset " + std::to_string(asset_id) + " is not in the index");
  }
  const auto slot = static_cast<size_t>(it->second);
  st.slot_of.erase(it);
  st.live[slot] = 0;
  Entry& e = st.entries[slot];
  st.pool.dead_rows += static_cast<size_t>(e.positions.rows());
  e.positions.resize(0, 3);
  st.RecomputeLevel(e.level);
  if (2 * st.pool.dead_rows >= st.pool.total()) st.pool.Compact(st.live, &st.entries);
  return Status::Ok();
}

Result<std::vector<IdentifyCandidate>> AssetIndex::Rank(const Eigen::MatrixX3d& suspect, int top_k,
                                                        const Progress& progress,
                                                        RankStats* stats_out) const {
  const Clock::time_point start = Clock::now();
  const State& st = *state_;
  const AssetIndexOptions& o = st.options;
  RankStats stats;
  const auto finish = [&](std::vector<IdentifyCandidate> out) {
    stats.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (stats_out) *stats_out = stats;
    return out;
  };
  if (top_k < 1) return InvalidArgument("top_k must be >= 1, got " + std::to_string(top_k));
  PM_RETURN_IF_ERROR(CheckDescribable(suspect, "suspect"));
  if (st.levels.empty()) return finish({});
  progress.Report(kStage, 0);
  const auto deadline = start + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(o.time_budget_seconds));
  std::atomic<bool> exhausted{false};
  const auto out_of_time = [&] {
    if (!exhausted && Clock::now() > deadline) exhausted = true;
    return exhausted.load();
  };
  {
    PM_ASSIGN_OR_RETURN(KdTree full, KdTree::Build(suspect));
    stats.suspect_spacing = MedianSpacing(full);
  }
  if (!(stats.suspect_spacing > 0)) {
    return FailedPrecondition("suspect: most points are duplicates (median spacing 0)");
  }

  // The suspect levels the index needs, each with the largest asset it meets.
  std::map<int, int32_t> wanted;
  for (const auto& [level, info] : st.levels) {
    for (int d = -o.level_offsets; d <= o.level_offsets; ++d) {
      if (level + d < 0 || level + d > kMaxSignatureLevel) continue;
      int32_t& m = wanted[level + d];
      m = std::max(m, info.max_downsampled);
    }
  }
  std::vector<SuspectLevel> levels;
  for (const auto& [level, largest] : wanted) {
    SuspectLevel l;
    l.level = level;
    l.voxel = stats.suspect_spacing * LevelRatio(level);
    levels.push_back(std::move(l));
  }
  DescribeOptions describe;
  describe.normal_neighbors = o.signature.normal_neighbors;
  describe.feature_radius_voxels = o.signature.feature_radius_voxels;
  describe.min_points = o.signature.min_points;
  describe.threads = 1;  // the levels run in parallel instead
  std::vector<Status> level_status(levels.size());
  PM_RETURN_IF_ERROR(ParallelFor(
      levels.size(), o.threads,
      [&](size_t i) -> Status {
        if (out_of_time()) return Status::Ok();
        SuspectLevel& l = levels[i];
        DescribeOptions d = describe;
        d.max_points =
            static_cast<Eigen::Index>(std::ceil(o.max_voxel_excess * wanted.at(l.level)));
        Result<Description> r =
            DescribeAtVoxel(suspect, l.voxel, d, o.max_query_descriptors, "suspect");
        if (!r.ok()) {
          // Too coarse (too few voxels) or too fine (too many cells) for this
          // level: not an error unless every level fails.
          if (r.status().code() == StatusCode::kCancelled) return r.status();
          level_status[i] = r.status();
          return Status::Ok();
        }
        l.description = std::move(r).value();
        MapToHellinger(l.description.descriptors.data(),
                       static_cast<size_t>(l.description.descriptors.rows()));
        l.described = l.description.descriptors.rows() > 0;
        return Status::Ok();
      },
      progress));
  stats.describe_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  for (SuspectLevel& l : levels) {
    if (!l.described) {
      stats.levels_skipped += 1;
      continue;
    }
    stats.levels_described += 1;
    const auto q = static_cast<size_t>(l.description.descriptors.rows());
    stats.queries += static_cast<int>(q);
    l.hits.resize(q * static_cast<size_t>(o.neighbors));
    l.counts.assign(q, 0);
  }
  if (stats.levels_described == 0) {
    if (exhausted) {
      stats.budget_exhausted = true;
      return finish({});
    }
    for (const Status& s : level_status) {
      if (!s.ok()) return s;
    }
    return FailedPrecondition(
        "suspect is too dense for every level of the index (more than max_voxel_excess times "
        "the largest asset's downsampled points)");
  }
  progress.Report(kStage, 0.4);

  // Search: every suspect descriptor against the whole pool.
  const Clock::time_point search_start = Clock::now();
  std::vector<std::pair<size_t, size_t>> units;  // (level, first query)
  for (size_t i = 0; i < levels.size(); ++i) {
    for (size_t q = 0; q < levels[i].counts.size(); q += kQueryBlock) units.push_back({i, q});
  }
  PM_RETURN_IF_ERROR(ParallelFor(
      units.size(), o.threads,
      [&](size_t u) -> Status {
        SuspectLevel& l = levels[units[u].first];
        const FpfhMatrix& queries = l.description.descriptors;
        const size_t end = std::min(l.counts.size(), units[u].second + kQueryBlock);
        for (size_t q = units[u].second; q < end; ++q) {
          DistinctSlots result(o.neighbors, st.pool.row_slot.data(), st.live.data());
          st.pool.Search(queries.data() + q * kDims, o.search_checks, &result);
          l.counts[q] = static_cast<uint8_t>(result.size());
          for (int r = 0; r < result.size(); ++r)
            l.hits[q * static_cast<size_t>(o.neighbors) + static_cast<size_t>(r)] = result.hit(r);
        }
        return Status::Ok();
      },
      progress));
  progress.Report(kStage, 0.7);
  const Clock::time_point verify_start = Clock::now();
  stats.search_seconds = std::chrono::duration<double>(verify_start - search_start).count();

  // Shortlist scores per (slot, offset). A query's hits are the nearest
  // distinct assets; one within reach of the query's level gains
  // 1 - d^2 / d_last^2, d_last being the farthest hit's distance: near the
  // background of unrelated assets it gains nothing, clearly nearer it
  // gains up to 1 (a soft ratio test: with hundreds of assets the true
  // one is rarely the single nearest, but often among the nearest few).
  const int offsets = 2 * o.level_offsets + 1;
  const size_t slots = st.entries.size();
  std::vector<float> votes(slots * static_cast<size_t>(offsets), 0.0f);
  for (SuspectLevel& l : levels) {
    for (size_t q = 0; q < l.counts.size(); ++q) {
      const int count = l.counts[q];
      if (count == 0) continue;
      const Hit* h = &l.hits[q * static_cast<size_t>(o.neighbors)];
      const float background = count > 1 ? h[count - 1].dist2 : 0.0f;
      for (int r = 0; r < std::max(1, count - 1); ++r) {
        const int offset = l.level - st.entries[static_cast<size_t>(h[r].slot)].level;
        if (std::abs(offset) > o.level_offsets) continue;
        const float w = count > 1 && background > 0 ? 1.0f - h[r].dist2 / background : 1.0f;
        if (!(w > 0)) continue;
        votes[static_cast<size_t>(h[r].slot) * static_cast<size_t>(offsets) +
              static_cast<size_t>(offset + o.level_offsets)] += w;
      }
    }
  }
  struct Scored {
    int32_t slot;
    float votes;
    int offset;
  };
  std::vector<Scored> scored;
  for (size_t s = 0; s < slots; ++s) {
    if (!st.live[s]) continue;
    float best = 0;
    int best_offset = 0;
    for (int d = 0; d < offsets; ++d) {
      const float v = votes[s * static_cast<size_t>(offsets) + static_cast<size_t>(d)];
      const int offset = d - o.level_offsets;
      // Ties: the offset nearer 0 (the spacing estimate is the prior).
      if (v > best || (v == best && v > 0 && std::abs(offset) < std::abs(best_offset))) {
        best = v;
        best_offset = offset;
      }
    }
    if (best > 0) scored.push_back({static_cast<int32_t>(s), best, best_offset});
  }
  std::sort(scored.begin(), scored.end(), [&](const Scored& a, const Scored& b) {
    if (a.votes != b.votes) return a.votes > b.votes;
    return st.entries[static_cast<size_t>(a.slot)].id < st.entries[static_cast<size_t>(b.slot)].id;
  });

  // Re-ranking of the shortlist: each candidate's own descriptors matched
  // exactly to the suspect's at its best offsets, and RANSAC.
  const size_t verify = std::min(scored.size(), static_cast<size_t>(o.verify_candidates));
  std::vector<IdentifyCandidate> out(scored.size());
  for (size_t i = 0; i < scored.size(); ++i) {
    out[i].asset_id = st.entries[static_cast<size_t>(scored[i].slot)].id;
    out[i].votes = scored[i].votes;
    out[i].level_offset = scored[i].offset;
  }
  std::atomic<int> verified{0};
  PM_RETURN_IF_ERROR(ParallelFor(
      verify, o.threads,
      [&](size_t i) -> Status {
        if (out_of_time()) return Status::Ok();
        const Scored& s = scored[i];
        const Entry& e = st.entries[static_cast<size_t>(s.slot)];
        // The offsets to check: the best, and any other with at least half its score.
        std::vector<int> check = {s.offset};
        for (int d = 0; d < offsets; ++d) {
          const int offset = d - o.level_offsets;
          const float v = votes[static_cast<size_t>(s.slot) * static_cast<size_t>(offsets) +
                                static_cast<size_t>(d)];
          if (offset != s.offset && v >= 0.5f * s.votes) check.push_back(offset);
        }
        Verification best;
        int best_offset = s.offset;
        Fit best_fit;
        Result<KdTree> asset_tree = KdTree::Build(e.positions.cast<double>());
        if (!asset_tree.ok()) return asset_tree.status();
        for (const int offset : check) {
          const SuspectLevel* l = nullptr;
          for (const SuspectLevel& candidate : levels) {
            if (candidate.level == e.level + offset && candidate.described) l = &candidate;
          }
          if (l == nullptr) continue;
          const std::vector<Correspondence> matches =
              MatchToAsset(l->description, st.pool.rows.data() + e.first_row * kDims,
                           e.positions.rows(), e.positions);
          const uint64_t seed =
              Mix(static_cast<uint64_t>(e.id) ^ Mix(static_cast<uint64_t>(offset + 8)));
          Verification v = Verify(matches, e.voxel, l->voxel, o, seed);
          if (v.inliers <= best.inliers) continue;
          // The pose: the hypothesis of the winning offset that fits best.
          Fit fit;
          for (const auto& [count, t] : v.hypotheses) {
            const Fit f = DenseFit(*asset_tree, l->description.positions, t, e.voxel, o);
            if (f.points > fit.points) fit = f;
          }
          best = std::move(v);
          best_fit = fit;
          best_offset = offset;
        }
        IdentifyCandidate& cand = out[i];
        cand.verified = true;
        cand.inliers = best.inliers;
        cand.score = best.inliers;
        if (best.inliers > 0) {
          cand.fit_points = best_fit.points;
          cand.level_offset = best_offset;
          cand.scale = best_fit.transform.Scale();
          cand.transform = best_fit.transform;
          cand.transform.translation += e.centroid;
        }
        verified += 1;
        return Status::Ok();
      },
      progress));
  stats.candidates_verified = verified.load();
  stats.verify_seconds = std::chrono::duration<double>(Clock::now() - verify_start).count();
  std::sort(out.begin(), out.end(), [](const IdentifyCandidate& a, const IdentifyCandidate& b) {
    if (a.inliers != b.inliers) return a.inliers > b.inliers;
    if (a.votes != b.votes) return a.votes > b.votes;
    return a.asset_id < b.asset_id;
  });
  if (out.size() > static_cast<size_t>(top_k)) out.resize(static_cast<size_t>(top_k));
  progress.Report(kStage, 1);
  stats.budget_exhausted = exhausted.load();
  return finish(std::move(out));
}

}  // namespace pointmark
