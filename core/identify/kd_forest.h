// Internal to core/identify: approximate nearest-neighbour search over
// float descriptor rows, by randomized kd-trees searched together with one
// priority queue and a bound on the rows examined (after Silpa-Anan and
// Hartley 2008, the method FLANN made common for SIFT-like descriptors).
// Exact kd-trees degrade to a brute-force scan in 33 dimensions; this trades
// a small loss of recall for a fixed cost per query.
//
// Each tree splits at the mean of a dimension drawn among the five of
// largest variance (over a sample of the node's rows), with a seeded
// generator: the forest is a function of its rows and seed. A query descends
// every tree to a leaf, then visits the pending branches in increasing order
// of their (approximate, plane-distance) bound until `checks` rows were
// examined and the result set is full.
//
// Thread safety: Build is not concurrent with anything; Search is const and
// may run concurrently.
#pragma once

#include <cstddef>
#include <cstdint>
#include <queue>
#include <vector>

namespace pointmark {

class KdForest {
 public:
  // Indexes rows [base, base + count) of the row-major array `rows` (dims
  // floats per row; the array must outlive the forest and its rows not
  // change; appending after them is fine if the caller passes the new data
  // pointer to Search).
  void Build(const float* rows, int dims, size_t base, size_t count, int trees, uint64_t seed);

  size_t base() const { return base_; }
  size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  // Bytes held by the nodes and permutations.
  size_t memory_bytes() const;

  // Offers rows to `result` (nanoflann-style: worstDist(), full(),
  // addPoint(distance2, global_row)); `distance2(query, row_pointer)` is the
  // metric. `rows` is the current array (it may have moved since Build).
  template <typename Result, typename Distance>
  void Search(const float* rows, const float* query, int checks, Distance distance2,
              Result* result) const;

 private:
  struct Node {
    int32_t dim = -1;  // < 0: a leaf over perm[begin, end)
    float split = 0;
    uint32_t first = 0;   // left child, or leaf begin
    uint32_t second = 0;  // right child, or leaf end
  };
  struct Tree {
    std::vector<Node> nodes;  // nodes[0] is the root
    std::vector<uint32_t> perm;
  };
  struct Branch {
    float bound;
    uint32_t tree;
    uint32_t node;
    bool operator>(const Branch& o) const {
      if (bound != o.bound) return bound > o.bound;
      if (tree != o.tree) return tree > o.tree;
      return node > o.node;
    }
  };
  template <typename Result, typename Distance>
  void Descend(const float* rows, const float* query, uint32_t tree, uint32_t node, float bound,
               Distance& distance2, Result* result, int* checked,
               std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>>* heap) const;

  int dims_ = 0;
  size_t base_ = 0;
  size_t count_ = 0;
  std::vector<Tree> trees_;
};

template <typename Result, typename Distance>
void KdForest::Descend(
    const float* rows, const float* query, uint32_t tree, uint32_t node, float bound,
    Distance& distance2, Result* result, int* checked,
    std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>>* heap) const {
  const Tree& t = trees_[tree];
  for (;;) {
    const Node& n = t.nodes[node];
    if (n.dim < 0) {
      for (uint32_t i = n.first; i < n.second; ++i) {
        const size_t row = base_ + t.perm[i];
        const float d = distance2(query, rows + row * static_cast<size_t>(dims_));
        if (d < result->worstDist()) result->addPoint(d, row);
      }
      *checked += static_cast<int>(n.second - n.first);
      return;
    }
    const float diff = query[n.dim] - n.split;
    const uint32_t near = diff < 0 ? n.first : n.second;
    const uint32_t far = diff < 0 ? n.second : n.first;
    const float far_bound = bound + diff * diff;
    if (far_bound < result->worstDist() || !result->full()) heap->push({far_bound, tree, far});
    node = near;
  }
}

template <typename Result, typename Distance>
void KdForest::Search(const float* rows, const float* query, int checks, Distance distance2,
                      Result* result) const {
  if (count_ == 0) return;
  std::priority_queue<Branch, std::vector<Branch>, std::greater<Branch>> heap;
  int checked = 0;
  for (uint32_t t = 0; t < trees_.size(); ++t)
    Descend(rows, query, t, 0, 0.0f, distance2, result, &checked, &heap);
  while (!heap.empty() && (checked < checks || !result->full())) {
    const Branch b = heap.top();
    heap.pop();
    if (result->full() && !(b.bound < result->worstDist())) continue;
    Descend(rows, query, b.tree, b.node, b.bound, distance2, result, &checked, &heap);
  }
}

}  // namespace pointmark
