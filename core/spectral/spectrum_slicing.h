// Spectrum slicing: the smallest eigenpairs of one connected block as several
// independent shift-invert Lanczos runs, each over a slice of the wanted part
// of the spectrum. Internal to SmallestEigenpairs (core/eigen_solver.h).
//
// Why: one Lanczos run for `count` pairs needs about 2.2 * count steps, and
// full reorthogonalization costs O(n * steps^2), the largest part of an
// embed. S slices of count / S pairs each cost about 1 / S of that in
// reorthogonalization (docs/performance.md, "Spectrum slicing").
//
// Method: slice 0 is the usual run at sigma < 0 (SPD). Slice p > 0 starts at
// the upper boundary b_p of the slice below it and runs Lanczos on
// (B - sigma_p I)^-1, sigma_p inside the slice (B - sigma_p I indefinite,
// factored without pivoting), converging the pairs nearest sigma_p on both
// sides; the inertia of that factorization (Sylvester's law: its negative
// pivots count the eigenvalues below sigma_p) says how many lie on each side.
// Each boundary is placed in the widest gap among a few pairs beyond the
// slice's share. The result is certified once, at the last boundary b: the
// LDL^T of B - b I has exactly `count` negative pivots, and every kept pair is
// a distinct eigenpair, so none of the `count` smallest is missing, which one
// plain Lanczos run cannot show. When the certificate or a slice fails, the
// whole block falls back to one plain run.
//
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "base/status.h"
#include "core/spectral/shift_invert_lanczos.h"

namespace pointmark {

struct SlicedPairs {
  LanczosPairs pairs;
  // Slices used; 1 when the block fell back to one plain run (or was asked to).
  int slices = 1;
  // Eigenvalues below the last boundary by inertia (== count when slices > 1;
  // -1 for a plain run, which has no certificate).
  int certified_count = -1;
};

// The `count` smallest eigenpairs of `block` (1 <= count < size) in
// `slices` slices (1 = one plain run). Slices hold at least 32 pairs: fewer
// are used when count is small. Fails as ShiftInvertLanczos does.
Result<SlicedPairs> SlicedLanczos(const Eigen::SparseMatrix<double>& block, int count,
                                  const LanczosSettings& settings, int slices);

}  // namespace pointmark
