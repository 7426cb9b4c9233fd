#include "core/watermark_bits.h"

#include <gtest/gtest.h>

#include <set>

#include "base/crc32.h"

namespace pointmark {
namespace {

TEST(WatermarkBitsTest, Sha1KnownAnswers) {
  // FIPS 180-1 appendix examples.
  EXPECT_EQ(ToHex(Sha1("abc")), "a9993e364706816aba3e25717850c26c9cd0d89d");
  EXPECT_EQ(ToHex(Sha1("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "84983e441c3bd26ebaae4aa1f95129e5e54670f1");
  EXPECT_EQ(ToHex(Sha1("")), "da39a3ee5e6b4b0d3255bfef95601890afd80709");
}

TEST(WatermarkBitsTest, Sha256KnownAnswer) {
  EXPECT_EQ(ToHex(Sha256("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(WatermarkBitsTest, Crc32KnownAnswers) {
  // The standard check value of CRC-32 (ISO 3309 / ITU-T V.42).
  EXPECT_EQ(Crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(Crc32(""), 0u);
  EXPECT_EQ(Crc32("The quick brown fox jumps over the lazy dog"), 0x414FA339u);
}

TEST(WatermarkBitsTest, Ran3KnownAnswers) {
  // Expected values from a separate Python transcription of the ran3 listing
  // in Numerical Recipes in C, 2nd ed., section 7.1 (integer version).
  Ran3 a(-1);
  const double expected_a[] = {0.298227348, 0.715119168, 0.033021107, 0.874393600, 0.534194424};
  for (double e : expected_a) EXPECT_DOUBLE_EQ(a.Next(), e);
  Ran3 b(-12345);
  const double expected_b[] = {0.860606660, 0.925464728, 0.418061483};
  for (double e : expected_b) EXPECT_DOUBLE_EQ(b.Next(), e);
}

TEST(WatermarkBitsTest, Ran3IsUniformInUnitInterval) {
  Ran3 rng(-987654321);
  double sum = 0;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double r = rng.Next();
    ASSERT_GE(r, 0.0);
    ASSERT_LT(r, 1.0);
    sum += r;
  }
  EXPECT_NEAR(sum / n, 0.5, 0.005);
}

PcaFrame SampleFrame() {
  PcaFrame f;
  f.eigenvalues << 3.0, 2.0, 0.5;
  f.axes = Eigen::Matrix3d::Identity();
  return f;
}

TEST(WatermarkBitsTest, CanonicalFrameBytesAreFixedText) {
  // The encoding is part of the escrow contract (docs/record-format.md).
  EXPECT_EQ(CanonicalFrameBytes(SampleFrame()), "3,2,0.5,1,0,0,0,1,0,0,0,1");
}

TEST(WatermarkBitsTest, HashIsSha1OfKeyThenFrame) {
  EXPECT_EQ(WatermarkHash("key", SampleFrame()), Sha1("key3,2,0.5,1,0,0,0,1,0,0,0,1"));
  EXPECT_NE(WatermarkHash("key", SampleFrame()), WatermarkHash("kez", SampleFrame()));
}

// Known answer from Python's hmac module: hmac.new(b"owner key",
// b"pointmark copy" + bytes(range(16)), hashlib.sha256).hexdigest().
TEST(WatermarkBitsTest, CopyKeyIsHmacSha256OfTheTaggedNonce) {
  CopyNonce nonce{};
  for (size_t i = 0; i < nonce.size(); ++i) nonce[i] = static_cast<uint8_t>(i);
  const std::string k = CopyKey("owner key", nonce);
  EXPECT_EQ(ToHex(reinterpret_cast<const uint8_t*>(k.data()), k.size()),
            "2dc92b042ec89e09cfc4048ba81a10173f602fa64c71bd694bafbb7e9c841d06");
  EXPECT_EQ(WatermarkHash("owner key", SampleFrame(), nonce), WatermarkHash(k, SampleFrame()));
  EXPECT_EQ(WatermarkHash("owner key", SampleFrame(), std::nullopt),
            WatermarkHash("owner key", SampleFrame()));
  nonce[15] ^= 1;
  EXPECT_NE(WatermarkHash("owner key", SampleFrame(), nonce), WatermarkHash(k, SampleFrame()));
  EXPECT_NE(RandomCopyNonce(), RandomCopyNonce());
}

TEST(WatermarkBitsTest, BitsAreMostSignificantFirst) {
  Sha1Digest h{};
  h[0] = 0xA0;  // 1010 0000
  h[1] = 0x01;
  const auto w = WatermarkBits(h, 16);
  const std::vector<uint8_t> expected = {1, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
  EXPECT_EQ(w, expected);
}

TEST(WatermarkBitsTest, SignsAreDeterministicPerKeyAndBalanced) {
  const Sha1Digest h = Sha1("some key");
  for (PrngMode mode : {PrngMode::kKeyed, PrngMode::kPaper}) {
    const auto s1 = ChipSigns(h, mode, 3, 1000);
    EXPECT_EQ(s1, ChipSigns(h, mode, 3, 1000));
    EXPECT_NE(s1, ChipSigns(Sha1("other key"), mode, 3, 1000));
    int plus = 0;
    for (int8_t s : s1) {
      ASSERT_TRUE(s == 1 || s == -1);
      plus += s == 1;
    }
    EXPECT_NEAR(plus, 500, 60);
    // A prefix request gives the prefix of the sequence.
    const auto s2 = ChipSigns(h, mode, 3, 300);
    EXPECT_TRUE(std::equal(s2.begin(), s2.end(), s1.begin()));
  }
}

TEST(WatermarkBitsTest, PaperSignsRepeatAcrossPatchesKeyedSignsDoNot) {
  const Sha1Digest h = Sha1("k");
  EXPECT_EQ(ChipSigns(h, PrngMode::kPaper, 0, 200), ChipSigns(h, PrngMode::kPaper, 1, 200));
  EXPECT_NE(ChipSigns(h, PrngMode::kKeyed, 0, 200), ChipSigns(h, PrngMode::kKeyed, 1, 200));
}

TEST(WatermarkBitsTest, PaperSignsFollowRan3SeededWithCrc) {
  const Sha1Digest h = Sha1("k");
  Ran3 rng(
      -static_cast<int64_t>(Crc32(std::string_view(reinterpret_cast<const char*>(h.data()), 20))));
  const auto s = ChipSigns(h, PrngMode::kPaper, 0, 50);
  for (int j = 0; j < 50; ++j) EXPECT_EQ(s[j], rng.Next() < 0.5 ? -1 : 1);
}

TEST(PrngModeTest, ParseIsTheInverseOfName) {
  EXPECT_EQ(PrngModeName(PrngMode::kKeyed), "keyed");
  EXPECT_EQ(PrngModeName(PrngMode::kPaper), "paper");
  for (PrngMode m : {PrngMode::kKeyed, PrngMode::kPaper}) {
    EXPECT_EQ(*ParsePrngMode(PrngModeName(m)), m);
  }
  EXPECT_EQ(ParsePrngMode("ran3").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark
