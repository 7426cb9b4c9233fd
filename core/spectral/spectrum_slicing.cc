#include "core/spectral/spectrum_slicing.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "core/spectral/ldlt_solver.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

constexpr int kMinSlicePairs = 32;
// Pairs converged beyond a slice's share, among which its upper boundary
// takes the widest gap: eigenvectors on both sides of a boundary come from
// different runs, and their orthogonality is residual / gap.
constexpr int kBoundaryCandidates = 8;

struct Boundary {
  int keep = 0;      // pairs of the slice below the boundary
  double value = 0;  // midpoint of the gap
};

// `values` increasing. The widest gap between values[i] and values[i + 1]
// for i + 1 within kBoundaryCandidates / 2 of `share` and at most `max_keep`
// (the last slice: at share).
Boundary ChooseBoundary(const Eigen::VectorXd& values, int share, int max_keep, bool last) {
  const int size = static_cast<int>(values.size());
  const int lo = last ? share : std::max(1, share - kBoundaryCandidates / 2);
  const int hi =
      last ? share : std::max(lo, std::min({size - 1, share + kBoundaryCandidates / 2, max_keep}));
  Boundary best{lo, 0};
  double widest = -1;
  for (int keep = lo; keep <= hi; ++keep) {
    const double gap = values[keep] - values[keep - 1];
    if (gap > widest) {
      widest = gap;
      best = {keep, 0.5 * (values[keep] + values[keep - 1])};
    }
  }
  return best;
}

// Sorts pairs by value, columns along.
void SortPairs(Eigen::VectorXd* values, Eigen::MatrixXd* vectors, Eigen::VectorXd* residuals) {
  std::vector<int> order(values->size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return (*values)[a] < (*values)[b]; });
  Eigen::VectorXd v(values->size()), r(values->size());
  Eigen::MatrixXd x(vectors->rows(), vectors->cols());
  for (size_t i = 0; i < order.size(); ++i) {
    v[i] = (*values)[order[i]];
    r[i] = (*residuals)[order[i]];
    x.col(i) = vectors->col(order[i]);
  }
  *values = std::move(v);
  *vectors = std::move(x);
  *residuals = std::move(r);
}

struct Slice {
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
  Eigen::VectorXd residuals;
  int steps = 0;
};

// Places sigma above `lower` so that about half of `want` pairs lie in
// (lower, sigma), checked by inertia; factors there. `found` eigenvalues lie
// below `lower`.
Result<std::pair<double, LdltSolver>> PlaceShift(ShiftedFactorizations* shifts, double lower,
                                                 double spacing, int want, int found) {
  double sigma = lower + 0.5 * spacing * want;
  Status last = Status::Ok();
  for (int attempt = 0; attempt < 6; ++attempt) {
    auto solver = shifts->Factor(sigma);
    if (!solver.ok()) {
      last = solver.status();
      sigma += 1e-3 * spacing;
      continue;
    }
    const int below = solver->negative_pivots() - found;
    if (below > (3 * want) / 4 || below < want / 4) {
      // Rescale the distance to lower by the count it held (Weyl: about linear).
      const double factor = 0.5 * want / std::max(1, below);
      sigma = lower + (sigma - lower) * std::clamp(factor, 0.25, 4.0);
      last = FailedPrecondition("shift placement did not settle");
      continue;
    }
    return std::pair<double, LdltSolver>{sigma, std::move(solver).value()};
  }
  return last;
}

// One slice above `lower` (found eigenvalues below it): `want` pairs converged,
// both sides of the shift.
Result<Slice> RunSlice(const SparseMatrix& block, ShiftedFactorizations* shifts, double lower,
                       double spacing, int want, int found, const LanczosSettings& settings,
                       double accept) {
  const Eigen::Index n = block.rows();
  PM_ASSIGN_OR_RETURN(auto placed, PlaceShift(shifts, lower, spacing, want, found));
  const double sigma = placed.first;
  const LdltSolver& op = placed.second;
  const int below = op.negative_pivots() - found;
  const int above = want - below;
  LanczosProcess lanczos(&block, sigma, &op);
  // The schedule of a plain run: checks at a few extensions cost less than
  // finer ones (each computes every Ritz pair).
  Eigen::Index target = AutoLanczosSubspace(want, static_cast<int>(n));
  const Eigen::Index growth = std::max(16, want / 8);
  for (int check = 1; check <= settings.max_checks; ++check) {
    lanczos.ExtendTo(target);
    const Eigen::Index d = lanczos.steps();
    if (d >= want) {
      PM_ASSIGN_OR_RETURN(LanczosProcess::Ritz ritz, lanczos.RitzPairs());
      // theta < 0 <-> lambda < sigma: the `below` most negative, the `above` largest.
      std::vector<int> cols;
      for (int i = 0; i < below; ++i) cols.push_back(i);
      for (int i = 0; i < above; ++i) cols.push_back(static_cast<int>(d) - 1 - i);
      bool converged = true;
      for (int c : cols) converged = converged && ritz.bound[c] <= accept;
      converged = converged && (below == 0 || ritz.theta[below - 1] < 0) &&
                  (above == 0 || ritz.theta[d - above] > 0);
      if (converged) {
        Slice out;
        out.values.resize(want);
        Eigen::MatrixXd s(d, want);
        for (int j = 0; j < want; ++j) {
          out.values[j] = sigma + 1.0 / ritz.theta[cols[j]];
          s.col(j) = ritz.s.col(cols[j]);
        }
        out.vectors = lanczos.RitzVectors(s);
        out.residuals = EigenResiduals(block, out.values, out.vectors);
        out.steps = static_cast<int>(d);
        if (out.residuals.maxCoeff() <= accept) {
          SortPairs(&out.values, &out.vectors, &out.residuals);
          if (!(out.values[0] > lower)) {
            return Internal("slice above " + std::to_string(lower) + " found " +
                            std::to_string(out.values[0]) + " below it");
          }
          return out;
        }
      }
    }
    if (lanczos.complete()) break;
    target = std::min(n, target + growth);
  }
  return Internal("slice of " + std::to_string(want) + " pairs above " + std::to_string(lower) +
                  " did not converge in " + std::to_string(lanczos.steps()) + " steps");
}

// Slices, or an error that sends the caller to one plain run. Only the last
// boundary is counted: every kept pair is a distinct eigenpair above the
// boundary below it, so when the inertia there equals `count`, none is
// missing anywhere below.
Result<SlicedPairs> Slices(const SparseMatrix& block, int count, LanczosSettings settings,
                           int slices) {
  settings.initial_subspace = 0;  // a fixed first check is for one plain run of `count`
  const double accept = settings.tolerance * ColumnSumNorm(block);
  ShiftedFactorizations shifts(block);
  SlicedPairs out;
  out.slices = slices;
  out.pairs.values.resize(count);
  out.pairs.vectors.resize(block.rows(), count);
  out.pairs.residuals.resize(count);
  int found = 0;
  double lower = 0;
  for (int p = 0; p < slices; ++p) {
    const bool last = p == slices - 1;
    const int remaining = count - found;
    const int share = last ? remaining : (remaining + slices - p - 1) / (slices - p);
    const int want = std::min<int>(static_cast<int>(block.rows()) - found - 1,
                                   share + (last ? 1 : kBoundaryCandidates / 2 + 1));
    if (want <= share) return FailedPrecondition("block too small to slice");
    Slice slice;
    if (p == 0) {
      Result<LdltSolver> op = shifts.Factor(settings.shift);
      if (!op.ok() || op->negative_pivots() > 0) return NotAboveShift(settings.shift);
      PM_ASSIGN_OR_RETURN(LanczosPairs pairs, SmallestByLanczos(block, *op, want, settings));
      slice = {std::move(pairs.values), std::move(pairs.vectors), std::move(pairs.residuals),
               pairs.steps};
    } else {
      if (found < 2) {
        return FailedPrecondition("one pair below: no spacing to place the next shift");
      }
      const int r = std::min(found - 1, 32);
      const double spacing = (out.pairs.values[found - 1] - out.pairs.values[found - 1 - r]) / r;
      if (!(spacing > 0)) return FailedPrecondition("no spacing to place the next shift");
      PM_ASSIGN_OR_RETURN(slice,
                          RunSlice(block, &shifts, lower, spacing, want, found, settings, accept));
    }
    const Boundary boundary =
        ChooseBoundary(slice.values, share, remaining - kMinSlicePairs / 2, last);
    out.pairs.values.segment(found, boundary.keep) = slice.values.head(boundary.keep);
    out.pairs.vectors.middleCols(found, boundary.keep) = slice.vectors.leftCols(boundary.keep);
    out.pairs.residuals.segment(found, boundary.keep) = slice.residuals.head(boundary.keep);
    out.pairs.steps += slice.steps;
    found += boundary.keep;
    lower = boundary.value;
    if (found == count) break;
  }
  if (found != count) return Internal("slices ended with " + std::to_string(found) + " pairs");
  PM_ASSIGN_OR_RETURN(int below, shifts.CountBelow(lower));
  if (below != count) {
    return FailedPrecondition("inertia at " + std::to_string(lower) + " counts " +
                              std::to_string(below) + " eigenvalues below, the slices found " +
                              std::to_string(count));
  }
  out.certified_count = below;
  out.pairs.max_residual = out.pairs.residuals.maxCoeff();
  return out;
}

}  // namespace

Result<SlicedPairs> SlicedLanczos(const SparseMatrix& block, int count,
                                  const LanczosSettings& settings, int slices) {
  slices = std::clamp(slices, 1, std::max(1, count / kMinSlicePairs));
  if (slices > 1) {
    auto sliced = Slices(block, count, settings, slices);
    if (sliced.ok()) return sliced;
  }
  SlicedPairs plain;
  PM_ASSIGN_OR_RETURN(plain.pairs, ShiftInvertLanczos(block, count, settings));
  return plain;
}

}  // namespace pointmark
