#include "core/identify/kd_forest.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace pointmark {
namespace {

constexpr uint32_t kLeafRows = 12;
// Rows sampled per node for the split statistics.
constexpr uint32_t kSampleRows = 48;
// The split dimension is drawn among this many of largest variance.
constexpr int kTopDims = 5;

}  // namespace

void KdForest::Build(const float* rows, int dims, size_t base, size_t count, int trees,
                     uint64_t seed) {
  dims_ = dims;
  base_ = base;
  count_ = count;
  trees_.assign(count == 0 ? 0 : static_cast<size_t>(trees), Tree{});
  std::vector<double> mean(static_cast<size_t>(dims)), var(static_cast<size_t>(dims));
  std::vector<int> order(static_cast<size_t>(dims));
  for (size_t ti = 0; ti < trees_.size(); ++ti) {
    Tree& t = trees_[ti];
    std::mt19937_64 rng(seed * 0x9e3779b97f4a7c15ull + ti);
    t.perm.resize(count);
    std::iota(t.perm.begin(), t.perm.end(), 0u);
    t.nodes.reserve(2 * count / kLeafRows + 1);
    t.nodes.push_back({});
    // (node, begin, end) still to split.
    struct Work {
      uint32_t node, begin, end;
    };
    std::vector<Work> stack = {{0, 0, static_cast<uint32_t>(count)}};
    while (!stack.empty()) {
      const Work w = stack.back();
      stack.pop_back();
      const uint32_t n = w.end - w.begin;
      const auto make_leaf = [&] {
        t.nodes[w.node].dim = -1;
        t.nodes[w.node].first = w.begin;
        t.nodes[w.node].second = w.end;
      };
      if (n <= kLeafRows) {
        make_leaf();
        continue;
      }
      // Mean and variance of each dimension over an even sample of the rows.
      const uint32_t step = std::max(1u, n / kSampleRows);
      std::fill(mean.begin(), mean.end(), 0.0);
      std::fill(var.begin(), var.end(), 0.0);
      uint32_t sampled = 0;
      for (uint32_t i = w.begin; i < w.end; i += step, ++sampled) {
        const float* r = rows + (base + t.perm[i]) * static_cast<size_t>(dims);
        for (int d = 0; d < dims; ++d) mean[static_cast<size_t>(d)] += r[d];
      }
      for (double& m : mean) m /= sampled;
      for (uint32_t i = w.begin; i < w.end; i += step) {
        const float* r = rows + (base + t.perm[i]) * static_cast<size_t>(dims);
        for (int d = 0; d < dims; ++d) {
          const double e = r[d] - mean[static_cast<size_t>(d)];
          var[static_cast<size_t>(d)] += e * e;
        }
      }
      std::iota(order.begin(), order.end(), 0);
      const int top = std::min(kTopDims, dims);
      std::partial_sort(order.begin(), order.begin() + top, order.end(), [&](int a, int b) {
        return var[static_cast<size_t>(a)] > var[static_cast<size_t>(b)] ||
               (var[static_cast<size_t>(a)] == var[static_cast<size_t>(b)] && a < b);
      });
      const int dim = order[static_cast<size_t>(rng() % static_cast<uint64_t>(top))];
      if (!(var[static_cast<size_t>(dim)] > 0)) {
        make_leaf();  // the sample is constant: rows are (nearly) duplicates
        continue;
      }
      const auto value = [&](uint32_t p) {
        return rows[(base + p) * static_cast<size_t>(dims) + static_cast<size_t>(dim)];
      };
      float split = static_cast<float>(mean[static_cast<size_t>(dim)]);
      auto mid = std::partition(t.perm.begin() + w.begin, t.perm.begin() + w.end,
                                [&](uint32_t p) { return value(p) < split; });
      uint32_t m = static_cast<uint32_t>(mid - t.perm.begin());
      if (m == w.begin || m == w.end) {
        // The mean did not separate the rows (skewed values): the midpoint
        // of the range does, unless the values are all equal.
        float lo = value(t.perm[w.begin]), hi = lo;
        for (uint32_t i = w.begin; i < w.end; ++i) {
          lo = std::min(lo, value(t.perm[i]));
          hi = std::max(hi, value(t.perm[i]));
        }
        split = lo + (hi - lo) / 2;
        mid = std::partition(t.perm.begin() + w.begin, t.perm.begin() + w.end,
                             [&](uint32_t p) { return value(p) < split; });
        if (mid == t.perm.begin() + w.begin) {
          // Rounding put the midpoint on the lowest value: split after it.
          mid = std::partition(t.perm.begin() + w.begin, t.perm.begin() + w.end,
                               [&](uint32_t p) { return value(p) <= split; });
          split = std::nextafter(split, hi);
        }
        m = static_cast<uint32_t>(mid - t.perm.begin());
        if (m == w.begin || m == w.end) {
          make_leaf();
          continue;
        }
      }
      const auto left = static_cast<uint32_t>(t.nodes.size());
      t.nodes.push_back({});
      t.nodes.push_back({});
      Node& node = t.nodes[w.node];
      node.dim = dim;
      node.split = split;
      node.first = left;
      node.second = left + 1;
      stack.push_back({left + 1, m, w.end});
      stack.push_back({left, w.begin, m});
    }
    t.nodes.shrink_to_fit();
  }
}

size_t KdForest::memory_bytes() const {
  size_t bytes = 0;
  for (const Tree& t : trees_)
    bytes += t.nodes.capacity() * sizeof(Node) + t.perm.capacity() * sizeof(uint32_t);
  return bytes;
}

}  // namespace pointmark
