// Timing of the spectral stage (docs/method.md embedding steps 2-3): kNN Laplacian build
// and SmallestEigenpairs, the paper's Figure 18 redone (patch size x number of
// eigenvectors), plus the variants docs/performance.md compares.
//
// Patches: random samples of a smooth height field, and, when the cloud file
// exists, the a points of the bunny nearest to one of its points. The cloud is
// $POINTMARK_BENCH_CLOUD, else the repository's tests/fixtures/bunny.ply; when
// it cannot be read the bunny rows are skipped. Single-threaded.
//
//   build/bench/eigen_bench --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <Spectra/MatOp/SparseSymShiftSolve.h>
#include <Spectra/SymEigsShiftSolver.h>

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/geometry/knn_graph.h"
#include "core/io/cloud_io.h"
#include "core/patching.h"
#include "core/spectral/eigen_solver.h"
#include "core/spectral/ldlt_solver.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;
constexpr int kNeighbors = 8;

Eigen::MatrixX3d SurfacePatch(int n, unsigned seed) { return testing::HeightFieldPatch(n, seed); }

const Eigen::MatrixX3d& BenchCloud() {
  static const Eigen::MatrixX3d cloud = [] {
    const char* env = std::getenv("POINTMARK_BENCH_CLOUD");
    Result<CloudFile> file = ReadCloudFile(env != nullptr ? env : POINTMARK_DEFAULT_BENCH_CLOUD);
    return file.ok() ? file->cloud().positions : Eigen::MatrixX3d();
  }();
  return cloud;
}

Eigen::MatrixX3d CloudPatch(int n) { return testing::NearestPatch(BenchCloud(), 1234, n); }

SparseMatrix PatchLaplacian(bool bunny, int a) {
  return *BuildKnnLaplacian(bunny ? CloudPatch(a) : SurfacePatch(a, 1), kNeighbors);
}

void BM_KnnLaplacian(benchmark::State& state, bool bunny) {
  const Eigen::MatrixX3d p = bunny ? CloudPatch(state.range(0)) : SurfacePatch(state.range(0), 1);
  for (auto _ : state) benchmark::DoNotOptimize(BuildKnnLaplacian(p, kNeighbors));
}

void BM_SmallestEigenpairs(benchmark::State& state, bool bunny, EigenSolverOptions options) {
  const SparseMatrix l = PatchLaplacian(bunny, state.range(0));
  const int count = static_cast<int>(state.range(1));
  double residual = 0, iterations = 0, orthogonality = 0;
  Eigen::MatrixXd vectors;
  for (auto _ : state) {
    auto pairs = SmallestEigenpairs(l, count, options);
    if (!pairs.ok()) {
      state.SkipWithError(pairs.status().ToString().c_str());
      return;
    }
    residual = pairs->max_residual;
    iterations = pairs->iterations;
    vectors = std::move(pairs->vectors);  // a pointer swap
    state.counters["lambda_m"] = pairs->values[count - 1];
    state.counters["runs"] = pairs->runs;
    state.counters["certified"] = pairs->certified;
  }
  // Measured once, outside the timed loop.
  orthogonality = (vectors.transpose() * vectors - Eigen::MatrixXd::Identity(count, count))
                      .cwiseAbs()
                      .maxCoeff();
  state.counters["residual"] = residual;
  state.counters["steps"] = iterations;
  state.counters["orth_error"] = orthogonality;
  state.counters["components"] = CountConnectedComponents(l);
}

// Baselines for docs/performance.md: Spectra's SymEigsShiftSolver, with its
// SparseLU shift-solve or with a SimplicialLDLT (AMD) shift-solve, ncv = 2m.
class LdltShiftSolve {
 public:
  using Scalar = double;
  explicit LdltShiftSolve(const SparseMatrix& l) : l_(l) {}
  Eigen::Index rows() const { return l_.rows(); }
  Eigen::Index cols() const { return l_.cols(); }
  void set_shift(double sigma) {
    SparseMatrix identity(l_.rows(), l_.cols());
    identity.setIdentity();
    factor_.compute(l_ - sigma * identity);
  }
  void perform_op(const double* x, double* y) const {
    Eigen::Map<Eigen::VectorXd>(y, l_.rows()) =
        factor_.solve(Eigen::Map<const Eigen::VectorXd>(x, l_.rows()));
  }

 private:
  const SparseMatrix& l_;
  Eigen::SimplicialLDLT<SparseMatrix, Eigen::Lower, Eigen::AMDOrdering<int>> factor_;
};

template <typename Op>
void BM_Spectra(benchmark::State& state, bool bunny) {
  const SparseMatrix l = PatchLaplacian(bunny, state.range(0));
  const int count = static_cast<int>(state.range(1));
  double residual = 0, restarts = 0;
  for (auto _ : state) {
    Op op(l);
    Spectra::SymEigsShiftSolver<Op> solver(op, count, 2 * count, -1e-2);
    solver.init();
    solver.compute(Spectra::SortRule::LargestMagn, 1000, 1e-10, Spectra::SortRule::SmallestAlge);
    const Eigen::MatrixXd v = solver.eigenvectors();
    residual = (l * v - v * solver.eigenvalues().asDiagonal()).colwise().norm().maxCoeff();
    restarts = static_cast<double>(solver.num_iterations());
  }
  state.counters["residual"] = residual;
  state.counters["restarts"] = restarts;
}

// The eigen stage of a whole embed, one thread: every patch of the bench
// cloud at the default patch size (1,680), m = a / 10, plain or sliced.
void BM_EigenStage(benchmark::State& state, int slices) {
  const Eigen::MatrixX3d& cloud = BenchCloud();
  auto patches = BuildPatches(cloud, 1680);
  if (!patches.ok()) {
    state.SkipWithError(patches.status().ToString().c_str());
    return;
  }
  std::vector<SparseMatrix> laplacians;
  for (const auto& idx : *patches) {
    Eigen::MatrixX3d p(static_cast<Eigen::Index>(idx.size()), 3);
    for (size_t i = 0; i < idx.size(); ++i) p.row(static_cast<Eigen::Index>(i)) = cloud.row(idx[i]);
    laplacians.push_back(*BuildKnnLaplacian(p, kNeighbors));
  }
  EigenSolverOptions options;
  options.slices = slices;
  double certified = 0, steps = 0;
  for (auto _ : state) {
    certified = steps = 0;
    for (const SparseMatrix& l : laplacians) {
      auto pairs = SmallestEigenpairs(l, static_cast<int>(l.rows() / 10), options);
      if (!pairs.ok()) {
        state.SkipWithError(pairs.status().ToString().c_str());
        return;
      }
      certified += pairs->certified;
      steps += pairs->iterations;
    }
  }
  state.counters["patches"] = static_cast<double>(laplacians.size());
  state.counters["certified"] = certified;
  state.counters["steps"] = steps;
}

// One solve with the LDL^T factor of the patch's L + 0.01 I (the operator of
// shift-invert Lanczos at sigma = -0.01): the largest item of the eigen stage.
void BM_LdltSolve(benchmark::State& state, bool bunny) {
  SparseMatrix l = PatchLaplacian(bunny, static_cast<int>(state.range(0)));
  for (Eigen::Index i = 0; i < l.rows(); ++i) l.coeffRef(i, i) += 0.01;
  Result<LdltSolver> solver = LdltSolver::Create(l);
  if (!solver.ok()) {
    state.SkipWithError(solver.status().ToString().c_str());
    return;
  }
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(l.rows(), -1, 1);
  for (auto _ : state) {
    solver->Solve(x, x);
    x /= x.norm();
    benchmark::DoNotOptimize(x.data());
  }
}

double Min(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

void Register(benchmark::internal::Benchmark* b) {
  b->Unit(benchmark::kMillisecond)->ComputeStatistics("min", Min);
}

void RegisterAll() {
  const bool have_cloud = BenchCloud().rows() >= 5000;
  std::vector<bool> sources = {false};
  if (have_cloud) sources.push_back(true);
  for (bool bunny : sources) {
    const std::string name = bunny ? "bunny" : "surface";
    Register(benchmark::RegisterBenchmark(("KnnLaplacian/" + name).c_str(), BM_KnnLaplacian, bunny)
                 ->DenseRange(1000, 5000, 1000));
    auto* table = benchmark::RegisterBenchmark(("SmallestEigenpairs/" + name).c_str(),
                                               BM_SmallestEigenpairs, bunny, EigenSolverOptions{});
    for (int a = 1000; a <= 5000; a += 1000) {
      for (int m : {64, 128, 160, 240, 320}) {
        if (m < a) table->Args({a, m});
      }
    }
    table->Args({2000, 200});
    Register(table);
    // The pipeline's patch (2,180 points, m = 218, docs/performance.md "One
    // patch"): steps and time against the tolerance and the first Krylov size.
    for (double tolerance : {1e-10, 1e-9, 1e-8, 1e-7}) {
      for (int subspace : {0, 340, 370}) {
        EigenSolverOptions options;
        options.tolerance = tolerance;
        options.subspace = subspace;
        char label[96];
        std::snprintf(label, sizeof label, "Tolerance/%s/%.0e/subspace:%d", name.c_str(), tolerance,
                      subspace);
        Register(benchmark::RegisterBenchmark(label, BM_SmallestEigenpairs, bunny, options)
                     ->Args({2180, 218}));
      }
    }
    // The same patch against the shift sigma of shift-invert.
    for (double shift : {-1e-3, -1e-2, -1e-1, -0.3, -1.0, -3.0}) {
      EigenSolverOptions options;
      options.shift = shift;
      char label[96];
      std::snprintf(label, sizeof label, "Shift/%s/%.0e", name.c_str(), shift);
      Register(benchmark::RegisterBenchmark(label, BM_SmallestEigenpairs, bunny, options)
                   ->Args({2180, 218}));
    }
    // The same patch against the number of spectrum slices.
    for (int slices : {1, 2, 3, 4}) {
      EigenSolverOptions options;
      options.slices = slices;
      Register(
          benchmark::RegisterBenchmark(("Slices/" + name + "/" + std::to_string(slices)).c_str(),
                                       BM_SmallestEigenpairs, bunny, options)
              ->Args({2180, 218}));
    }
    if (bunny) {
      for (int slices : {1, 0}) {
        Register(benchmark::RegisterBenchmark(
            ("EigenStage/cloud/" + std::string(slices == 1 ? "plain" : "sliced")).c_str(),
            BM_EigenStage, slices));
      }
    }
    auto* solve =
        benchmark::RegisterBenchmark(("LdltSolve/" + name).c_str(), BM_LdltSolve, bunny)->Arg(2180);
    Register(solve);
    solve->Unit(benchmark::kMicrosecond);
    // Cost per point against patch size at the pipeline's m = a / u, u = 10:
    // median splits leave patches anywhere in [S, 2S), S = 1680 by default.
    Register(benchmark::RegisterBenchmark(("PerPoint/" + name).c_str(), BM_SmallestEigenpairs,
                                          bunny, EigenSolverOptions{})
                 ->Args({1680, 168})
                 ->Args({2000, 200})
                 ->Args({2400, 240})
                 ->Args({2800, 280})
                 ->Args({3360, 336}));
    Register(benchmark::RegisterBenchmark(("SpectraSparseLU/" + name).c_str(),
                                          BM_Spectra<Spectra::SparseSymShiftSolve<double>>, bunny)
                 ->Args({2000, 200}));
    Register(benchmark::RegisterBenchmark(("SpectraLDLT/" + name).c_str(),
                                          BM_Spectra<LdltShiftSolve>, bunny)
                 ->Args({2000, 200}));
  }
  // Dense/Lanczos crossover, m = a / 10 as in the pipeline.
  EigenSolverOptions dense, lanczos;
  dense.dense_below = std::numeric_limits<int>::max();
  lanczos.dense_below = 0;
  for (const auto& [name, options] : {std::pair{"Dense", dense}, std::pair{"Lanczos", lanczos}}) {
    auto* b = benchmark::RegisterBenchmark((std::string("Crossover") + name + "/surface").c_str(),
                                           BM_SmallestEigenpairs, false, options);
    for (int a : {30, 50, 70, 100, 200, 400}) b->Args({a, a / 10});
    Register(b);
  }
}

}  // namespace
}  // namespace pointmark

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  pointmark::RegisterAll();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
