#include "core/extract/registration.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "core/extract/icp.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/point_cloud.h"
#include "core/geometry/point_spacing.h"
#include "core/io/cloud_io.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

constexpr double kPi = 3.14159265358979323846;

// An ellipsoid: symmetric under every axis-sign flip, so PCA signs are arbitrary.
Eigen::MatrixX3d Ellipsoid(int n) {
  return testing::FibonacciSphere(n) * Eigen::Vector3d(2.0, 1.2, 0.7).asDiagonal();
}

// RMS over rows of |registered(suspect_i) - original_i|: rows correspond.
double PointError(const RegistrationResult& r, const Eigen::MatrixX3d& suspect,
                  const Eigen::MatrixX3d& original) {
  return std::sqrt(
      (r.suspect_to_original.Apply(suspect) - original).rowwise().squaredNorm().mean());
}

Eigen::MatrixX3d Rows(const Eigen::MatrixX3d& p, const std::vector<int>& rows) {
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = p.row(rows[i]);
  return out;
}

// A global-registration budget no run reaches, even under the sanitizers:
// results must not depend on the machine's speed.
RegistrationOptions Patient() {
  RegistrationOptions options;
  options.global.time_budget_seconds = 120;
  return options;
}

class RegistrationTest : public ::testing::Test {
 protected:
  RegistrationTest()
      : original_(testing::Blob(8000)), diagonal_(ComputeBoundingBox(original_).Diagonal()) {}
  Eigen::MatrixX3d original_;
  double diagonal_;
};

TEST_F(RegistrationTest, RecoversRandomSimilarities) {
  for (unsigned seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
    std::mt19937 rng(seed);
    const AffineTransform truth = testing::RandomSimilarity(rng);
    const Eigen::MatrixX3d suspect = truth.Apply(original_);
    auto r = Register(original_, suspect, {}, Patient());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_LT(PointError(*r, suspect, original_), 1e-4 * diagonal_) << "seed " << seed;
    EXPECT_NEAR(r->suspect_to_original.Scale() * truth.Scale(), 1, 1e-6) << "seed " << seed;
    EXPECT_GT(r->overlap, 0.99);
  }
}

TEST_F(RegistrationTest, SimilarityOfHalfTheRowsShuffled) {
  // 50 % random removal and a shuffled order: rows no longer correspond, so
  // check the recovered map against the true inverse.
  std::mt19937 rng(11);
  const AffineTransform truth = testing::RandomSimilarity(rng);
  std::vector<int> rows(static_cast<size_t>(original_.rows()));
  std::iota(rows.begin(), rows.end(), 0);
  std::shuffle(rows.begin(), rows.end(), rng);
  rows.resize(rows.size() / 2);
  const Eigen::MatrixX3d kept = Rows(original_, rows);
  const Eigen::MatrixX3d suspect = truth.Apply(kept);
  auto r = Register(original_, suspect, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT(PointError(*r, suspect, kept), 1e-4 * diagonal_);
}

TEST_F(RegistrationTest, SimilarityWithOutliers) {
  std::mt19937 rng(21);
  const AffineTransform truth = testing::RandomSimilarity(rng);
  const Eigen::Index n = original_.rows();
  const Eigen::Index outliers = n / 20;
  Eigen::MatrixX3d noisy(n + outliers, 3);
  noisy.topRows(n) = original_;
  const BoundingBox box = ComputeBoundingBox(original_);
  std::uniform_real_distribution<double> unit(0, 1);
  for (Eigen::Index i = 0; i < outliers; ++i) {
    for (int c = 0; c < 3; ++c) {
      noisy(n + i, c) = box.min(c) + (box.max(c) - box.min(c)) * (1.4 * unit(rng) - 0.2);
    }
  }
  const Eigen::MatrixX3d suspect = truth.Apply(noisy);
  auto r = Register(original_, suspect, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT(PointError(*r, suspect.topRows(n), original_), 1e-4 * diagonal_);
}

TEST_F(RegistrationTest, SimilarityWithNoise) {
  std::mt19937 rng(31);
  const AffineTransform truth = testing::RandomSimilarity(rng);
  std::normal_distribution<double> normal(0, 1e-3 * diagonal_);
  Eigen::MatrixX3d noisy = original_;
  for (Eigen::Index i = 0; i < noisy.size(); ++i) noisy.data()[i] += normal(rng);
  const Eigen::MatrixX3d suspect = truth.Apply(noisy);
  auto r = Register(original_, suspect, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // The noise stays (about 1.7e-3 of the diagonal per point); the map must not add to it.
  const double noise_rms = std::sqrt((noisy - original_).rowwise().squaredNorm().mean());
  const double after = PointError(*r, suspect, original_);
  EXPECT_LT(after, noise_rms * 1.05);
  // The recovered map against the truth, on noise-free points.
  const Eigen::MatrixX3d clean = truth.Apply(original_);
  // Nearest-point pairing on a curved surface biases point-to-plane ICP by a
  // small fraction of the noise (measured: 0.1 of it here).
  EXPECT_LT(PointError(*r, clean, original_), 0.25 * noise_rms);
}

TEST_F(RegistrationTest, SymmetricObjectAlignsUpToSymmetry) {
  const Eigen::MatrixX3d ellipsoid = Ellipsoid(6000);
  const KdTree tree = std::move(KdTree::Build(ellipsoid)).value();
  for (unsigned seed : {7u, 8u, 9u}) {
    std::mt19937 rng(seed);
    const AffineTransform truth = testing::RandomSimilarity(rng);
    const Eigen::MatrixX3d suspect = truth.Apply(ellipsoid);
    auto r = Register(ellipsoid, suspect, {}, Patient());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    // Any symmetry of the ellipsoid is a valid answer: check the residual to
    // the surface (nearest-point distances), not the transform.
    const Eigen::VectorXd d2 = NearestDistances2(tree, r->suspect_to_original.Apply(suspect));
    EXPECT_LT(std::sqrt(d2.mean()), 1e-4 * ComputeBoundingBox(ellipsoid).Diagonal())
        << "seed " << seed;
  }
}

TEST_F(RegistrationTest, UntransformedCropShortCircuitsToIdentity) {
  std::vector<int> rows;
  for (int i = 0; i < original_.rows(); ++i) {
    if (original_(i, 0) > 0.2) rows.push_back(i);
  }
  const Eigen::MatrixX3d half = Rows(original_, rows);
  auto r = Register(original_, half, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->method, "icp");
  EXPECT_LT(PointError(*r, half, half), 1e-9 * diagonal_);
  EXPECT_LT(r->rms, 1e-9 * diagonal_);
}

// Issue 11: an 8-bit quantized copy left in place was registered through a
// flipped PCA candidate (the shape's PCA axes are symmetric, so the flip fits
// as well) and the watermark was lost. Coarse quantization puts the identity's
// residual above the accept threshold, so the other hypotheses are tried; the
// identity must keep its ties.
TEST_F(RegistrationTest, InPlaceQuantizedCopyIsNotLostToAFlippedCandidate) {
  const Eigen::MatrixX3d ellipsoid = Ellipsoid(6000);
  const KdTree tree = std::move(KdTree::Build(ellipsoid)).value();
  const double step = 2 * MedianSpacing(tree);
  const Eigen::MatrixX3d quantized = (ellipsoid / step).array().round().matrix() * step;
  auto r = Register(ellipsoid, quantized, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_GT(r->rms, 0.5 * 0.5 * step) << "quantization too fine to leave the identity shortcut";
  EXPECT_EQ(r->method, "icp");
  EXPECT_LT((r->suspect_to_original.linear - Eigen::Matrix3d::Identity()).norm(), 0.01);
  EXPECT_LT(r->suspect_to_original.translation.norm(), step);
}

// The recovered map against the truth on the rows the suspect kept: RMS
// distance, as a share of the original's diagonal.
double KeptRowsError(const RegistrationResult& r, const AffineTransform& truth,
                     const Eigen::MatrixX3d& kept) {
  return std::sqrt((r.suspect_to_original.Apply(truth.Apply(kept)) - kept)
                       .rowwise()
                       .squaredNorm()
                       .mean()) /
         ComputeBoundingBox(kept).Diagonal();
}

TEST_F(RegistrationTest, AutoRecoversAQuarterInAnyPose) {
  for (unsigned seed : {11u, 12u, 13u}) {
    std::mt19937 rng(seed);
    const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
    std::normal_distribution<double> normal(0, 1);
    const Eigen::Vector3d direction(normal(rng), normal(rng), normal(rng));
    const Eigen::MatrixX3d quarter = testing::CropAlong(original_, direction, 0.75);
    auto r = Register(original_, truth.Apply(quarter), {}, Patient());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_LT(KeptRowsError(*r, truth, quarter), 1e-3) << "seed " << seed << " " << r->method;
    EXPECT_GT(r->overlap, 0.95) << "seed " << seed;
  }
}

TEST_F(RegistrationTest, AutoRecoversACopyBesideTwiceItsPointsOfClutter) {
  const Eigen::Index n = original_.rows();
  Eigen::MatrixX3d scene(3 * n, 3);
  scene.topRows(n) = original_;
  scene.bottomRows(2 * n) = testing::Torus(static_cast<int>(2 * n), Eigen::Vector3d(5, 0.5, 0), 4);
  std::mt19937 rng(14);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  auto r = Register(original_, truth.Apply(scene), {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT(KeptRowsError(*r, truth, original_), 1e-3) << r->method;
  EXPECT_NEAR(r->overlap, 1.0 / 3, 0.05);
  // Clutter is not residual: the RMS is over the overlapping share.
  EXPECT_LT(r->rms, 1e-3 * diagonal_);
}

// The inverse of a similarity, nudged: 2 degrees, 2 % scale, 1 % of the
// diagonal of translation, as a ranking's coarse pose would be.
AffineTransform NudgedInverse(const AffineTransform& t, double diagonal) {
  AffineTransform inverse;
  inverse.linear = t.linear.inverse();
  inverse.translation = -inverse.linear * t.translation;
  AffineTransform nudge;
  nudge.linear =
      1.02 *
      Eigen::AngleAxisd(2 * kPi / 180, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  nudge.translation = Eigen::Vector3d(0.01 * diagonal, 0, 0);
  return nudge.Compose(inverse);
}

TEST_F(RegistrationTest, PoseHintNearTheTruthIsRefinedToIt) {
  const Eigen::Index n = original_.rows();
  Eigen::MatrixX3d scene(3 * n, 3);
  scene.topRows(n) = original_;
  scene.bottomRows(2 * n) = testing::Torus(static_cast<int>(2 * n), Eigen::Vector3d(5, 0.5, 0), 4);
  std::mt19937 rng(21);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  RegistrationOptions options = Patient();
  options.pose_hint = NudgedInverse(truth, diagonal_);
  auto r = Register(original_, truth.Apply(scene), {}, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->method, "hint+icp");
  EXPECT_LT(KeptRowsError(*r, truth, original_), 1e-3);
}

// A hint is the whole registration: a wrong one is not rescued, but its
// result says so (little of the suspect lies on the original).
TEST_F(RegistrationTest, WrongPoseHintGivesALowOverlap) {
  std::mt19937 rng(22);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d half = testing::CropAlong(original_, Eigen::Vector3d(0, 1, 1), 0.5);
  RegistrationOptions options = Patient();
  // The pose of some other suspect: far from this one's.
  options.pose_hint = NudgedInverse(testing::RandomSimilarity(rng, 0.5, 2), diagonal_);
  auto r = Register(original_, truth.Apply(half), {}, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->method, "hint+icp");
  EXPECT_GT(KeptRowsError(*r, truth, half), 0.05);
  EXPECT_LT(r->overlap, 0.5);
  // Without the hint the search finds it.
  auto searched = Register(original_, truth.Apply(half), {}, Patient());
  ASSERT_TRUE(searched.ok()) << searched.status().ToString();
  EXPECT_LT(KeptRowsError(*searched, truth, half), 1e-3) << searched->method;
}

TEST_F(RegistrationTest, AutoFitsAnAffineCopyWithoutCorrespondences) {
  std::mt19937 rng(15);
  AffineTransform truth = testing::RandomSimilarity(rng, 1, 1);
  Eigen::Matrix3d shear = Eigen::Matrix3d::Identity();
  shear(0, 1) = 0.25;
  shear(1, 2) = -0.2;
  truth.linear = truth.linear * Eigen::Vector3d(1.4, 0.7, 1.1).asDiagonal() * shear;
  auto r = Register(original_, truth.Apply(original_), {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NE(r->method.find("affine"), std::string::npos) << r->method;
  EXPECT_LT(KeptRowsError(*r, truth, original_), 1e-4) << r->method;
}

TEST_F(RegistrationTest, AffineGuardKeepsASimilarityCopyASimilarity) {
  // An affine fit always lowers the residual a little; without a clear gain
  // the similarity (the simpler explanation) stays.
  std::mt19937 rng(16);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d quarter = testing::CropAlong(original_, Eigen::Vector3d(1, 1, 0), 0.75);
  auto r = Register(original_, truth.Apply(quarter), {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->method.find("affine"), std::string::npos) << r->method;
}

TEST_F(RegistrationTest, GlobalModeRecoversAHalfInAnyPose) {
  std::mt19937 rng(17);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d half = testing::CropAlong(original_, Eigen::Vector3d(0, 1, -1), 0.5);
  RegistrationOptions options = Patient();
  options.mode = RegistrationMode::kGlobal;
  const OriginalFeatures features =
      std::move(ComputeOriginalFeatures(original_, options.global)).value();
  options.original_features = &features;
  auto r = Register(original_, truth.Apply(half), {}, options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->method, "global+icp");
  EXPECT_LT(KeptRowsError(*r, truth, half), 1e-3);
}

TEST_F(RegistrationTest, DegenerateSuspectIsALowOverlapWithANote) {
  // Points on a line have no surface to describe: a weak answer that says
  // why, not an error or a crash.
  Eigen::MatrixX3d line(500, 3);
  for (int i = 0; i < 500; ++i) line.row(i) << 0.01 * i, 0.02 * i, -0.005 * i;
  auto r = Register(original_, line, {}, Patient());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->note.empty());
  EXPECT_LT(r->overlap, 0.5);
}

TEST_F(RegistrationTest, CropWithSmallMotionByIcp) {
  std::vector<int> rows;
  for (int i = 0; i < original_.rows(); ++i) {
    if (original_(i, 0) > 0) rows.push_back(i);
  }
  const Eigen::MatrixX3d half = Rows(original_, rows);
  AffineTransform motion;
  motion.linear = Eigen::AngleAxisd(0.1, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  motion.translation = Eigen::Vector3d(0.05, -0.03, 0.02);
  const Eigen::MatrixX3d suspect = motion.Apply(half);
  for (RegistrationMode mode : {RegistrationMode::kAuto, RegistrationMode::kIcp}) {
    RegistrationOptions options = Patient();
    options.mode = mode;
    auto r = Register(original_, suspect, {}, options);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->method, "icp");
    EXPECT_LT(PointError(*r, suspect, half), 1e-4 * diagonal_);
  }
}

TEST_F(RegistrationTest, AffineFromNoisyCorrespondencesPlusIcp) {
  AffineTransform truth;
  truth.linear << 1.2, 0.25, -0.1, 0.1, 0.8, 0.2, -0.15, 0.05, 1.1;
  truth.translation = Eigen::Vector3d(0.5, -1, 2);
  const Eigen::MatrixX3d suspect = truth.Apply(original_);
  std::mt19937 rng(41);
  std::normal_distribution<double> noise(0, 5e-3 * diagonal_);
  std::vector<Correspondence> pairs;
  for (int i = 0; i < 7; ++i) {
    const Eigen::Index row = (i * 1117 + 300) % original_.rows();
    Correspondence c{original_.row(row).transpose(), suspect.row(row).transpose()};
    c.suspect += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    pairs.push_back(c);
  }
  for (RegistrationMode mode : {RegistrationMode::kAffine, RegistrationMode::kAuto}) {
    RegistrationOptions options = Patient();
    options.mode = mode;
    auto r = Register(original_, suspect, pairs, options);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->method, "affine+icp");
    EXPECT_LT(PointError(*r, suspect, original_), 1e-4 * diagonal_);
  }
  // Without ICP the noisy pairs alone give a worse but sane fit.
  RegistrationOptions plain;
  plain.mode = RegistrationMode::kAffine;
  plain.icp_iterations = 0;
  auto r = Register(original_, suspect, pairs, plain);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->method, "affine");
  EXPECT_LT(PointError(*r, suspect, original_), 0.05 * diagonal_);
}

TEST_F(RegistrationTest, FitAffineIsExactOnExactPairs) {
  AffineTransform truth;
  truth.linear << 0.9, 0.3, 0.0, -0.2, 1.1, 0.4, 0.1, 0.0, 0.7;
  truth.translation = Eigen::Vector3d(1, 2, 3);
  std::vector<Correspondence> pairs;
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d o = original_.row(i * 1500).transpose();
    // The map goes suspect -> original, so the suspect is the inverse image.
    pairs.push_back({o, truth.linear.inverse() * (o - truth.translation)});
  }
  auto fit = FitAffine(pairs);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_LT((fit->linear - truth.linear).norm(), 1e-9);
  EXPECT_LT((fit->translation - truth.translation).norm(), 1e-9);
}

TEST_F(RegistrationTest, AffineRejectsTooFewOrCoplanarCorrespondences) {
  std::vector<Correspondence> two = {{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0)},
                                     {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 0, 0)}};
  RegistrationOptions options = Patient();
  options.mode = RegistrationMode::kAffine;
  auto r = Register(original_, original_, two, options);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message(), "affine registration needs at least 4 correspondences, got 2");

  std::vector<Correspondence> coplanar;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d p(i, i * i, 0);  // all in z = 0
    coplanar.push_back({p, p});
  }
  auto flat = Register(original_, original_, coplanar, options);
  ASSERT_FALSE(flat.ok());
  EXPECT_EQ(flat.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(flat.status().message().find("coplanar"), std::string::npos) << flat.status().message();
}

TEST_F(RegistrationTest, NoneIsIdentity) {
  std::mt19937 rng(3);
  const Eigen::MatrixX3d suspect = testing::RandomSimilarity(rng).Apply(original_);
  RegistrationOptions options = Patient();
  options.mode = RegistrationMode::kNone;
  auto r = Register(original_, suspect, {}, options);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->method, "none");
  EXPECT_EQ(r->suspect_to_original.linear, Eigen::Matrix3d::Identity());
  EXPECT_EQ(r->suspect_to_original.translation, Eigen::Vector3d::Zero());
  EXPECT_GT(r->rms, 0);
}

TEST_F(RegistrationTest, PcaModeRecoversSimilarity) {
  std::mt19937 rng(13);
  const Eigen::MatrixX3d suspect = testing::RandomSimilarity(rng).Apply(original_);
  RegistrationOptions options = Patient();
  options.mode = RegistrationMode::kPca;
  auto r = Register(original_, suspect, {}, options);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->method, "pca+icp");
  EXPECT_LT(PointError(*r, suspect, original_), 1e-4 * diagonal_);
}

TEST_F(RegistrationTest, IcpScaleGuardHolds) {
  // Started far off with free scale, ICP must not shrink the suspect to a point.
  const KdTree tree = std::move(KdTree::Build(original_)).value();
  AffineTransform bad;
  bad.linear = Eigen::AngleAxisd(2.5, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  bad.translation = Eigen::Vector3d(1.5, 0, 0);
  IcpOptions options;
  options.model = IcpModel::kSimilarity;
  options.max_scale_change = 1.3;
  auto r = RefineByIcp(tree, original_.topRows(2000), bad, options);
  ASSERT_TRUE(r.ok());
  EXPECT_GE(r->transform.Scale(), 1 / 1.3 - 1e-12);
  EXPECT_LE(r->transform.Scale(), 1.3 + 1e-12);
}

TEST_F(RegistrationTest, RejectsBadInput) {
  RegistrationOptions options = Patient();
  options.trim_fraction = 0;
  EXPECT_EQ(Register(original_, original_, {}, options).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(Register(original_, original_.topRows(3), {}, Patient()).status().code(),
            StatusCode::kInvalidArgument);
  Eigen::MatrixX3d bad = original_;
  bad(5, 1) = std::nan("");
  EXPECT_EQ(Register(original_, bad, {}, Patient()).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(Register(bad, original_, {}, Patient()).status().code(), StatusCode::kInvalidArgument);
}

TEST(BunnyRegistrationTest, RecoversSimilaritiesOfTheBunny) {
  auto file = ReadCloudFile(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  const Eigen::MatrixX3d& bunny = file->cloud().positions;
  const double diagonal = ComputeBoundingBox(bunny).Diagonal();
  // A watermark-sized displacement (RMS 0.1 % of the diagonal) on a copy.
  std::mt19937 rng(17);
  std::normal_distribution<double> normal(0, 1e-3 * diagonal / std::sqrt(3.0));
  Eigen::MatrixX3d marked = bunny;
  for (Eigen::Index i = 0; i < marked.size(); ++i) marked.data()[i] += normal(rng);
  for (unsigned seed : {1u, 2u, 3u}) {
    std::mt19937 g(seed);
    const AffineTransform truth = testing::RandomSimilarity(g);
    const Eigen::MatrixX3d suspect = truth.Apply(bunny);
    auto r = Register(bunny, suspect, {}, Patient());
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->method, "pca+icp");
    EXPECT_LT(PointError(*r, suspect, bunny), 1e-4 * diagonal) << "seed " << seed;

    auto m = Register(bunny, truth.Apply(marked), {}, Patient());
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    // The map itself, on unmarked points: well below the displacement.
    EXPECT_LT(PointError(*m, suspect, bunny), 1e-4 * diagonal) << "seed " << seed;
  }
  // Untransformed marked copy: the identity candidate wins at once.
  auto same = Register(bunny, marked, {}, Patient());
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->method, "icp");
  EXPECT_LT(PointError(*same, bunny, bunny), 1e-4 * diagonal);
  EXPECT_GT(same->overlap, 0.99);
}

TEST(ParseCorrespondencesTest, ParsesPairsCommentsAndBlankLines) {
  auto pairs = ParseCorrespondences(
      "# original then suspect\n"
      "1 2 3 4 5 6\n"
      "\n"
      "  -1.5e-3, 0.25,+7   8 9 10  # trailing comment\r\n"
      "0 0 0 1 1 1");
  ASSERT_TRUE(pairs.ok()) << pairs.status().ToString();
  ASSERT_EQ(pairs->size(), 3u);
  EXPECT_EQ((*pairs)[0].original, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ((*pairs)[0].suspect, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ((*pairs)[1].original, Eigen::Vector3d(-1.5e-3, 0.25, 7));
  EXPECT_EQ((*pairs)[1].suspect, Eigen::Vector3d(8, 9, 10));
  EXPECT_EQ((*pairs)[2].suspect, Eigen::Vector3d(1, 1, 1));
  auto empty = ParseCorrespondences("# nothing\n\n");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
}

TEST(ParseCorrespondencesTest, ErrorsNameTheLine) {
  auto few = ParseCorrespondences("1 2 3 4 5 6\n# ok\n1 2 3 4 5\n");
  ASSERT_FALSE(few.ok());
  EXPECT_EQ(few.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(few.status().message().rfind("line 3:", 0), 0u) << few.status().message();
  EXPECT_NE(few.status().message().find("got 5"), std::string::npos);

  auto many = ParseCorrespondences("1 2 3 4 5 6 7\n");
  ASSERT_FALSE(many.ok());
  EXPECT_EQ(many.status().message().rfind("line 1:", 0), 0u) << many.status().message();

  auto word = ParseCorrespondences("\n\n1 2 x 4 5 6\n");
  ASSERT_FALSE(word.ok());
  EXPECT_EQ(word.status().message(), "line 3: 'x' is not a number");

  auto infinite = ParseCorrespondences("1 2 3 4 5 inf\n");
  ASSERT_FALSE(infinite.ok());
  EXPECT_EQ(infinite.status().message().rfind("line 1:", 0), 0u);
}

// Found by the correspondences fuzz target: a bad token was echoed whole, so
// a 1 MB line gave a 1 MB error message (it reaches the client as a status).
// The token is quoted cut to 40 bytes, non-printable bytes as '?'.
TEST(ParseCorrespondencesTest, RegressionLongBadTokenIsCutInTheMessage) {
  const std::string token = "49" + std::string(100000, '\xae');
  auto r = ParseCorrespondences("1 2 3 4 5 6\n" + token + " 0 0 0 0 0\n");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "line 2: '49" + std::string(38, '?') + "...' is not a number");
}

TEST(RegistrationModeTest, ParseIsTheInverseOfName) {
  for (RegistrationMode m :
       {RegistrationMode::kAuto, RegistrationMode::kPca, RegistrationMode::kIcp,
        RegistrationMode::kAffine, RegistrationMode::kNone}) {
    EXPECT_EQ(*ParseRegistrationMode(RegistrationModeName(m)), m);
  }
  EXPECT_EQ(*ParseRegistrationMode(""), RegistrationMode::kAuto);
  EXPECT_EQ(ParseRegistrationMode("rigid").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark
