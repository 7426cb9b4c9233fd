#include "core/watermark.h"

#include <gtest/gtest.h>

#include <limits>
#include <mutex>
#include <random>

#include "core/extract/global_registration.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/point_spacing.h"
#include "core/io/cloud_io.h"

#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using testing::SmallParams;
using testing::WavySheet;

VerifyOptions NoRegistration() { return testing::InPlace(); }

TEST(WatermarkTest, InverseTransformAtStrengthZeroReproducesTheInput) {
  const PointCloud cloud = WavySheet(3000, 1);
  WatermarkParams p = SmallParams();
  p.strength = 0;
  auto r = Embed(cloud, "key", p);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_LT((r->marked.positions - cloud.positions).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(r->distortion.max, (r->marked.positions - cloud.positions).rowwise().norm().maxCoeff());
}

TEST(WatermarkTest, EmbedThenVerifyIsPresentWithFullCorrelation) {
  const PointCloud cloud = WavySheet(4000, 2);
  auto r = Embed(cloud, "owner key", SmallParams());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  for (RegistrationMode mode : {RegistrationMode::kNone, RegistrationMode::kAuto}) {
    VerifyOptions o;
    o.registration = mode;
    auto v = Verify(cloud, r->record, "owner key", r->marked, o);
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_TRUE(v->present);
    EXPECT_TRUE(v->paper_rule_present);
    EXPECT_DOUBLE_EQ(v->c_hat, 1.0);
    EXPECT_LE(v->p_value, 1e-9);
    EXPECT_EQ(v->patches_tested, static_cast<int>(r->record.patches.size()));
    for (const auto& patch : v->patches) EXPECT_DOUBLE_EQ(patch.coverage, 1.0);
  }
}

// Found on pieces of a laser scan (identify bench, issue 11): a marked copy
// left in place scored C_hat 0.77, log10 p -8.6, because each displacement
// was measured against the original point, and the scan's own MLS fit error
// (scan lines 7 times denser along than across, duplicate points, 0.1 mm
// depth steps) came in with the mark. The fixture is that piece: 3,057
// points cut from table_scene_lms400 by the identify bench's median splits.
// Measured against the original's own MLS surface, the fit error cancels.
TEST(WatermarkTest, RegressionScanPieceMarkIsNotDrownedByItsOwnFitError) {
  Result<CloudFile> file = ReadCloudFile(testing::FixturePath("table_scan_piece.ply"));
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  const PointCloud& scan = file->cloud();
  auto r = Embed(scan, "owner key", WatermarkParams{}, testing::FixedCopy());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  VerifyOptions paper = NoRegistration();
  paper.reference_resampling = false;
  auto with_reference = Verify(scan, r->record, "owner key", r->marked, NoRegistration());
  auto paper_form = Verify(scan, r->record, "owner key", r->marked, paper);
  ASSERT_TRUE(with_reference.ok() && paper_form.ok());
  EXPECT_TRUE(with_reference->present);
  EXPECT_GT(with_reference->c_hat, 0.95);
  EXPECT_LT(with_reference->log10_p_value, 2 * paper_form->log10_p_value)
      << "reference " << with_reference->log10_p_value << ", paper " << paper_form->log10_p_value;
  // The original itself carries no displacement at all now (every chip 0),
  // and the wrong key stays absent.
  auto unmarked = Verify(scan, r->record, "owner key", scan, NoRegistration());
  auto wrong = Verify(scan, r->record, "someone else", r->marked, NoRegistration());
  ASSERT_TRUE(unmarked.ok() && wrong.ok());
  EXPECT_FALSE(unmarked->present);
  EXPECT_FALSE(wrong->present);
}

// The escrowed own-surface reference is the one Verify would compute (both
// rounded to float the same way), so a verify that reads it decides exactly
// as one that does not; a reference of another cloud's size is not used.
TEST(WatermarkTest, EscrowedOwnSurfaceReferenceGivesTheSameChipsAsComputingIt) {
  Result<CloudFile> file = ReadCloudFile(testing::FixturePath("table_scan_piece.ply"));
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  const PointCloud& scan = file->cloud();
  auto r = Embed(scan, "owner key", WatermarkParams{}, testing::FixedCopy());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  OriginalFeatures features;
  ASSERT_TRUE(AddOwnSurfaceReference(scan.positions, 2, &features).ok());
  VerifyOptions escrowed = NoRegistration();
  escrowed.original_features = &features;
  auto computed = ExtractSpectra(scan, r->record, r->marked, NoRegistration());
  auto read = ExtractSpectra(scan, r->record, r->marked, escrowed);
  ASSERT_TRUE(computed.ok() && read.ok());
  EXPECT_EQ(read->chips, computed->chips);

  // Offsets that are not the reference (here: all zero, the paper's form)
  // change the chips, so the test above could tell them apart.
  OriginalFeatures zero;
  zero.own_surface_offsets = Eigen::MatrixX3f::Zero(scan.size(), 3);
  escrowed.original_features = &zero;
  auto paper = ExtractSpectra(scan, r->record, r->marked, escrowed);
  ASSERT_TRUE(paper.ok());
  EXPECT_NE(paper->chips, computed->chips);
  zero.own_surface_offsets = Eigen::MatrixX3f::Zero(scan.size() - 1, 3);
  auto ignored = ExtractSpectra(scan, r->record, r->marked, escrowed);
  ASSERT_TRUE(ignored.ok());
  EXPECT_EQ(ignored->chips, computed->chips);
}

// Regression: a copy left in place was accepted at once only when its ICP
// residual was below half a point spacing; on a large, dense cloud the mark
// itself moves points by more (a 1M-point tile of bunnies: 0.1 % of its
// diagonal is several spacings), so every in-place Verify ran the whole
// hypothesis search, global registration included (9.8 s of 11.6). The
// residual a copy in place shows is the mark's own: that is accepted too.
TEST(WatermarkTest, RegressionCopyInPlaceWithAMarkWiderThanItsSpacingSkipsTheSearch) {
  const PointCloud cloud = WavySheet(6000, 31);
  WatermarkParams p = SmallParams();
  auto tree = KdTree::Build(cloud.positions);
  ASSERT_TRUE(tree.ok());
  const double diagonal = ComputeBoundingBox(cloud.positions).Diagonal();
  // Mark RMS alpha sqrt(3/u) l of two spacings.
  p.strength = 2 * MedianSpacing(*tree) / (std::sqrt(3.0 / p.freq_usage) * diagonal);
  auto r = Embed(cloud, "owner key", p, testing::FixedCopy());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::vector<std::string> stages;
  std::mutex mu;
  Progress progress;
  progress.report = [&](std::string_view stage, double) {
    std::lock_guard lock(mu);
    if (stages.empty() || stages.back() != stage) stages.emplace_back(stage);
  };
  VerifyOptions automatic;
  automatic.registration_budget_seconds = 60;
  auto v = Verify(cloud, r->record, "owner key", r->marked, automatic, progress);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->present);
  EXPECT_EQ(v->registration, "icp");
  for (const std::string& stage : stages) {
    EXPECT_EQ(stage.find("global"), std::string::npos) << "stage " << stage;
  }
}

TEST(WatermarkTest, UnmarkedOriginalAndWrongKeyAreAbsent) {
  const PointCloud cloud = WavySheet(4000, 3);
  auto r = Embed(cloud, "owner key", SmallParams());
  ASSERT_TRUE(r.ok());
  auto unmarked = Verify(cloud, r->record, "owner key", cloud, NoRegistration());
  ASSERT_TRUE(unmarked.ok());
  EXPECT_FALSE(unmarked->present);
  auto wrong = Verify(cloud, r->record, "someone else", r->marked, NoRegistration());
  ASSERT_TRUE(wrong.ok());
  EXPECT_FALSE(wrong->present);
  EXPECT_GT(wrong->p_value, 1e-3);
}

TEST(WatermarkTest, RmsDisplacementFollowsTheFormula) {
  // RMS = alpha * sqrt(3 / u) * l when the basis is orthonormal.
  const PointCloud cloud = WavySheet(5000, 4);
  const WatermarkParams p = SmallParams();
  auto r = Embed(cloud, "k", p);
  ASSERT_TRUE(r.ok());
  const double predicted = p.strength * std::sqrt(3.0 / p.freq_usage);
  // m = floor(a / u) makes the realised fraction slightly below 1/u.
  EXPECT_NEAR(r->distortion.rms_fraction, predicted, 0.03 * predicted);
}

TEST(WatermarkTest, EmbeddingIsDeterministicForAKeyAndNonce) {
  const PointCloud cloud = WavySheet(2000, 5);
  EmbedOptions same;
  same.copy_nonce = CopyNonce{7};
  auto a = Embed(cloud, "k", SmallParams(), same);
  auto b = Embed(cloud, "k", SmallParams(), same);
  auto c = Embed(cloud, "k2", SmallParams(), same);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->marked.positions, b->marked.positions);
  EXPECT_NE(a->marked.positions, c->marked.positions);
  EXPECT_EQ(a->record.copy_nonce, same.copy_nonce);
  EmbedOptions paper;
  paper.paper_hash = true;
  auto d = Embed(cloud, "k", SmallParams(), paper);
  auto e = Embed(cloud, "k", SmallParams(), paper);
  ASSERT_TRUE(d.ok() && e.ok());
  EXPECT_FALSE(d->record.copy_nonce.has_value());
  EXPECT_EQ(d->marked.positions, e->marked.positions);
  EXPECT_NE(d->marked.positions, a->marked.positions);
}

TEST(WatermarkTest, TooFewPointsNamesTheRule) {
  WatermarkParams p;  // 56/3/10: a_min = 1680
  auto r = Embed(WavySheet(900, 6), "k", p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().message(), "cloud has 900 points, parameters need at least u*c*w = 1680");
}

// Found by the record fuzz target: a record (or an Embed request) with chip
// rate 16777226 and u = 392 overflowed the int u*c*w inside Validate (UBSan:
// signed integer overflow). The ranges are bounded first now, and a patch
// size whose basis could not be held is refused before any solve.
TEST(WatermarkTest, RegressionHugeChipRateOrPatchSizeIsRefusedWithoutOverflow) {
  WatermarkParams p;
  p.bits = 98;
  p.chip_rate = 16777226;
  p.freq_usage = 392;
  Status s = p.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "chip rate must be in 1..100, got 16777226");
  p.chip_rate = 3;
  s = p.Validate();
  EXPECT_EQ(s.message(), "frequency usage u must be in 1..100, got 392");

  p = WatermarkParams{};
  p.patch_size = 12955;  // the largest S whose bases fit 256 MiB at u = 10
  EXPECT_TRUE(p.Validate().ok()) << p.Validate().ToString();
  p.patch_size = 12956;
  s = p.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("patch size 12956 with u = 10 allows a patch basis of 256.1 MiB"),
            std::string::npos)
      << s.ToString();
  // The bound itself must not overflow (found by the fuzz target too).
  p.patch_size = std::numeric_limits<int>::max();
  p.freq_usage = 1;
  p.chip_rate = 1;
  s = p.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("more than the limit of 256 MiB"), std::string::npos) << s.ToString();
}

TEST(WatermarkTest, VerifyRejectsAnOriginalThatIsNotTheRecordsOriginal) {
  const PointCloud cloud = WavySheet(2000, 7);
  auto r = Embed(cloud, "k", SmallParams());
  ASSERT_TRUE(r.ok());
  PointCloud other = cloud;
  other.positions(10, 2) += 1e-3;
  auto v = Verify(other, r->record, "k", r->marked);
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kInvalidArgument);
}

TEST(WatermarkTest, StreamedBasesMatchKeptBasesAndVerify) {
  const PointCloud cloud = WavySheet(3000, 8);
  std::vector<PatchBasis> streamed;
  std::mutex mu;
  EmbedOptions options;
  options.basis_sink = [&](size_t k, PatchBasis basis) {
    std::lock_guard<std::mutex> lock(mu);
    if (streamed.size() <= k) streamed.resize(k + 1);
    streamed[k] = std::move(basis);
    return Status::Ok();
  };
  auto r = Embed(cloud, "k", SmallParams(), options);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->record.bases.empty());
  VerifyOptions vo = NoRegistration();
  vo.basis_source = [&](size_t k) -> Result<PatchBasis> { return streamed[k]; };
  auto v = Verify(cloud, r->record, "k", r->marked, vo);
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->present);
  // Recomputing from the original gives the same eigenvalues (a lost cache).
  auto again = ComputePatchBasis(cloud, r->record, 1);
  ASSERT_TRUE(again.ok());
  EXPECT_LT((again->eigenvalues - streamed[1].eigenvalues).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(WatermarkTest, LayoutSinkSeesTheFinalLayoutBeforeAnyBasis) {
  const PointCloud cloud = WavySheet(4000, 12);
  std::mutex mu;
  int layouts = 0, bases_before_layout = 0;
  std::vector<std::vector<int32_t>> seen;
  std::vector<size_t> basis_rows;
  EmbedOptions options;
  options.threads = 3;
  options.copy_nonce = CopyNonce{9};
  options.layout_sink = [&](const EmbedRecord& record) {
    std::lock_guard<std::mutex> lock(mu);
    ++layouts;
    seen = record.patches;
    return Status::Ok();
  };
  options.basis_sink = [&](size_t k, PatchBasis basis) {
    std::lock_guard<std::mutex> lock(mu);
    bases_before_layout += layouts == 0;
    if (basis_rows.size() <= k) basis_rows.resize(k + 1);
    basis_rows[k] = static_cast<size_t>(basis.vectors.rows());
    return Status::Ok();
  };
  auto r = Embed(cloud, "k", SmallParams(), options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(layouts, 1);
  EXPECT_EQ(bases_before_layout, 0);
  EXPECT_EQ(seen, r->record.patches);
  ASSERT_EQ(basis_rows.size(), seen.size());
  for (size_t k = 0; k < seen.size(); ++k) EXPECT_EQ(basis_rows[k], seen[k].size());
  // The order patches are worked on does not change the result.
  EmbedOptions serial;
  serial.threads = 1;
  serial.copy_nonce = options.copy_nonce;
  auto one = Embed(cloud, "k", SmallParams(), serial);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->marked.positions, r->marked.positions);
  // A failing layout sink stops embedding with its error.
  options.layout_sink = [](const EmbedRecord&) { return Internal("disk full"); };
  EXPECT_EQ(Embed(cloud, "k", SmallParams(), options).status().message(), "disk full");
}

TEST(WatermarkTest, ColorsAreEmbeddedAndVerified) {
  const PointCloud cloud = WavySheet(4000, 9, /*colors=*/true);
  WatermarkParams p = SmallParams();
  p.colors = true;
  p.strength = 0;  // colors alone carry the mark
  p.color_strength = 0.01;
  auto r = Embed(cloud, "k", p);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_GT(r->distortion.color_rms, 0);
  PointCloud rounded = r->marked;
  rounded.colors = rounded.colors.array().round().cwiseMax(0).cwiseMin(255);
  auto v = Verify(cloud, r->record, "k", rounded, NoRegistration());
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->colors_checked);
  EXPECT_TRUE(v->present) << v->p_value;
}

TEST(WatermarkTest, WrongKeyPValuesAreCalibrated) {
  // Over many wrong keys the share with p <= x stays near x.
  const PointCloud cloud = WavySheet(2000, 10);
  auto r = Embed(cloud, "owner", SmallParams(), testing::FixedCopy());
  ASSERT_TRUE(r.ok());
  const int trials = 150;
  int below_10 = 0, below_50 = 0;
  for (int t = 0; t < trials; ++t) {
    auto v = Verify(cloud, r->record, "wrong " + std::to_string(t), r->marked, NoRegistration());
    ASSERT_TRUE(v.ok());
    below_10 += v->p_value <= 0.10;
    below_50 += v->p_value <= 0.50;
    EXPECT_FALSE(v->present);
  }
  EXPECT_LE(below_10, 0.10 * trials * 1.6);
  EXPECT_GE(below_10, 0.10 * trials * 0.3);
  EXPECT_LE(below_50, 0.50 * trials * 1.2);
  EXPECT_GE(below_50, 0.50 * trials * 0.6);
}

// Registration picks among hypotheses by geometry alone, so the p-value
// needs no correction for the search: wrong keys on a suspect that went
// through the whole search (cropped, in a random pose) stay calibrated.
TEST(WatermarkTest, WrongKeysStayCalibratedThroughTheRegistrationSearch) {
  PointCloud cloud;
  cloud.positions = testing::Blob(3000);
  auto r = Embed(cloud, "owner", SmallParams(), testing::FixedCopy());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::mt19937 rng(3);
  const AffineTransform pose = testing::RandomSimilarity(rng, 0.5, 2);
  PointCloud suspect;
  suspect.positions =
      pose.Apply(testing::CropAlong(r->marked.positions, Eigen::Vector3d(1, -0.5, 0.2), 0.5));
  VerifyOptions options;
  options.registration_budget_seconds = 120;  // results independent of the machine's speed
  const OriginalFeatures features =
      std::move(ComputeOriginalFeatures(cloud.positions, GlobalRegistrationOptions())).value();
  options.original_features = &features;

  auto owner = Verify(cloud, r->record, "owner", suspect, options);
  ASSERT_TRUE(owner.ok()) << owner.status().ToString();
  ASSERT_TRUE(owner->present) << owner->registration << " p " << owner->p_value;
  EXPECT_NE(owner->registration, "icp");  // the search ran

  const int keys = 40;
  double sum = 0;
  for (int t = 0; t < keys; ++t) {
    auto v = Verify(cloud, r->record, "wrong " + std::to_string(t), suspect, options);
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_FALSE(v->present) << "key " << t << ": p " << v->p_value;
    EXPECT_EQ(v->registration, owner->registration);  // the choice ignores the key
    sum += v->p_value;
  }
  EXPECT_GE(sum / keys, 0.25);
  EXPECT_LE(sum / keys, 0.75);
}

TEST(WatermarkTest, TooFewOrDegenerateSuspectPointsAreAbsentWithTheReason) {
  const PointCloud cloud = WavySheet(3000, 4);
  auto r = Embed(cloud, "k", SmallParams());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  PointCloud three;
  three.positions = r->marked.positions.topRows(3);
  auto v = Verify(cloud, r->record, "k", three, {});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_FALSE(v->present);
  EXPECT_EQ(v->patches_tested, 0);
  EXPECT_EQ(v->registration_note, "suspect has 3 points, registration needs at least 4");

  PointCloud line;
  line.positions.resize(400, 3);
  for (int i = 0; i < 400; ++i) line.positions.row(i) << 0.002 * i, 0.001 * i, 0;
  v = Verify(cloud, r->record, "k", line, {});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_FALSE(v->present);
  EXPECT_FALSE(v->registration_note.empty());
}

}  // namespace
}  // namespace pointmark
