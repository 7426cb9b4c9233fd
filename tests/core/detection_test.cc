#include "core/extract/detection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pointmark {
namespace {

std::vector<int8_t> RandomSigns(size_t m, std::mt19937_64& rng) {
  std::vector<int8_t> s(m);
  for (auto& v : s) v = (rng() & 1) ? 1 : -1;
  return s;
}

std::vector<uint8_t> RandomBits(size_t w, std::mt19937_64& rng) {
  std::vector<uint8_t> b(w);
  for (auto& v : b) v = rng() & 1;
  return b;
}

TEST(DetectionTest, NoiselessMarkGivesFullCorrelation) {
  std::mt19937_64 rng(1);
  const auto bits = RandomBits(56, rng);
  const auto signs = RandomSigns(200, rng);
  std::vector<double> s(200);
  // Unattacked: s_j = 3 * alpha * l * p_j * (2 M_j - 1).
  for (size_t j = 0; j < s.size(); ++j) s[j] = 3 * 0.01 * signs[j] * (bits[j % 56] ? 1 : -1);
  const auto st = ComputePatchStatistics(s, signs, bits);
  EXPECT_DOUBLE_EQ(st.correlation, 1.0);
  EXPECT_EQ(st.erasures, 0);
  EXPECT_NEAR(st.z, std::sqrt(200.0), 1e-9);
}

TEST(DetectionTest, AllZeroSignalIsErasuresNotMatches) {
  // Regression: a fully masked patch must not score the share of zero bits.
  std::mt19937_64 rng(2);
  const auto bits = RandomBits(16, rng);
  const auto st = ComputePatchStatistics(std::vector<double>(96, 0.0), RandomSigns(96, rng), bits);
  EXPECT_EQ(st.correlation, 0.0);
  EXPECT_EQ(st.erasures, 16);
  EXPECT_FALSE(st.has_signal);
}

TEST(DetectionTest, ZScoreIsStandardNormalUnderRandomSigns) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> s(300);
  for (auto& v : s) v = noise(rng) * (1 + std::abs(noise(rng)));  // heavy-ish tails
  const auto bits = RandomBits(56, rng);
  double sum = 0, sum2 = 0;
  const int trials = 4000;
  for (int t = 0; t < trials; ++t) {
    const double z = ComputePatchStatistics(s, RandomSigns(300, rng), bits).z;
    sum += z;
    sum2 += z * z;
  }
  EXPECT_NEAR(sum / trials, 0.0, 0.06);
  EXPECT_NEAR(sum2 / trials, 1.0, 0.08);
}

TEST(DetectionTest, CombinedPValueIsCalibratedUnderTheNull) {
  std::mt19937_64 rng(4);
  std::normal_distribution<double> z(0.0, 1.0);
  const int trials = 20000;
  int below_01 = 0, below_05 = 0, below_20 = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<double> scores(20);
    for (auto& v : scores) v = z(rng);
    const auto d = CombinePatchScores(scores);
    below_01 += d.p_value <= 0.01;
    below_05 += d.p_value <= 0.05;
    below_20 += d.p_value <= 0.20;
    ASSERT_GE(d.p_value_bound, d.p_value);
  }
  // Valid (never above x beyond noise) and not wildly conservative.
  EXPECT_LE(below_01, trials * 0.01 * 1.25);
  EXPECT_GE(below_01, trials * 0.01 * 0.5);
  EXPECT_LE(below_05, trials * 0.05 * 1.1);
  EXPECT_GE(below_05, trials * 0.05 * 0.5);
  EXPECT_LE(below_20, trials * 0.20 * 1.05);
  EXPECT_GE(below_20, trials * 0.20 * 0.5);
}

TEST(DetectionTest, OneStrongPatchOrManyWeakOnesAreDetected) {
  std::vector<double> one(30, 0.0);
  one[7] = 9.0;
  EXPECT_LT(CombinePatchScores(one).p_value, 1e-12);
  std::vector<double> many(30, 1.5);  // no single patch is convincing
  EXPECT_LT(CombinePatchScores(many).p_value, 1e-12);
  EXPECT_GT(CombinePatchScores({1.5}).p_value, 0.05);
  EXPECT_EQ(CombinePatchScores({}).p_value, 1.0);
}

TEST(DetectionTest, Log10TailIsContinuousAndFiniteWhereTheTailUnderflows) {
  for (double z : {1.0, 5.0, 20.0, 29.9}) {
    EXPECT_NEAR(NormalUpperTailLog10(z), std::log10(NormalUpperTail(z)),
                1e-6 * std::abs(std::log10(NormalUpperTail(z))));
  }
  EXPECT_NEAR(NormalUpperTailLog10(30.0), std::log10(NormalUpperTail(30.0)), 1e-4);
  EXPECT_EQ(NormalUpperTail(45.0), 0.0);
  EXPECT_NEAR(NormalUpperTailLog10(45.0), -441.7, 0.5);  // -z^2/2/ln10 - log10(z sqrt(2 pi))
  std::vector<double> strong(16, 45.0);
  const auto d = CombinePatchScores(strong);
  EXPECT_EQ(d.p_value, 0.0);
  EXPECT_LT(d.log10_p_value, -400);
}

TEST(SidakCorrectionTest, CorrectsForTheAssetsConsideredAndStaysFiniteInLog) {
  // Ordinary values: 1 - (1 - p)^n.
  CorrectedPValue c = SidakCorrection(1e-3, -3, 10);
  EXPECT_NEAR(c.p_value, 1 - std::pow(1 - 1e-3, 10), 1e-15);
  EXPECT_NEAR(c.log10_p_value, std::log10(1 - std::pow(1 - 1e-3, 10)), 1e-12);
  // Large p: stays at most 1.
  c = SidakCorrection(0.5, std::log10(0.5), 1000);
  EXPECT_LE(c.p_value, 1.0);
  EXPECT_NEAR(c.p_value, 1.0, 1e-12);
  // Tiny p: n p, exactly in log.
  c = SidakCorrection(1e-200, -200, 100);
  EXPECT_NEAR(c.p_value / 1e-198, 1.0, 1e-9);
  EXPECT_NEAR(c.log10_p_value, -198, 1e-9);
  // Underflowed p: p stays 0, its log is log10 p + log10 n.
  c = SidakCorrection(0, -400, 1000);
  EXPECT_EQ(c.p_value, 0);
  EXPECT_DOUBLE_EQ(c.log10_p_value, -397);
  // Subnormal corrected values come from the log too.
  c = SidakCorrection(1e-310, -310, 10);
  EXPECT_NEAR(c.log10_p_value, -309, 1e-9);
  // One asset: no correction; p = 1 or NaN: nothing to claim.
  c = SidakCorrection(1e-8, -8, 1);
  EXPECT_EQ(c.p_value, 1e-8);
  EXPECT_EQ(c.log10_p_value, -8);
  c = SidakCorrection(1, 0, 50);
  EXPECT_EQ(c.p_value, 1);
  c = SidakCorrection(std::nan(""), 0, 50);
  EXPECT_EQ(c.p_value, 1);
  EXPECT_EQ(c.log10_p_value, 0);
}

}  // namespace
}  // namespace pointmark
