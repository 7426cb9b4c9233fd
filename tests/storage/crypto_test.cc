#include "storage/crypto.h"

#include <gtest/gtest.h>

namespace pointmark::storage {
namespace {

std::string Unhex(std::string_view hex) { return *HexDecode(hex); }

// Published vectors are the oracle here (FIPS 180-2, RFC 4231, RFC 5869, RFC 4648).
TEST(CryptoTest, Sha256MatchesFipsVector) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  Sha256Hasher h;
  h.Update("a");
  h.Update("");
  h.Update("bc");
  EXPECT_EQ(HexEncode(h.Finish()), Sha256Hex("abc"));
  h.Update("abc");  // reset after Finish
  EXPECT_EQ(HexEncode(h.Finish()), Sha256Hex("abc"));
}

TEST(CryptoTest, HmacMatchesRfc4231Case2) {
  EXPECT_EQ(HexEncode(HmacSha256("Jefe", "what do ya want for nothing?")),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
}

TEST(CryptoTest, HkdfMatchesRfc5869Case1) {
  Result<std::string> okm = HkdfSha256(std::string(22, '\x0b'), Unhex("000102030405060708090a0b0c"),
                                       Unhex("f0f1f2f3f4f5f6f7f8f9"), 42);
  ASSERT_TRUE(okm.ok()) << okm.status().ToString();
  EXPECT_EQ(HexEncode(*okm),
            "3cb25f25faacd57a90434f64d0362f2a2d2d0a90cf1a5a4c5db02d56ecc4c5bf34007208d5b887185865");
}

TEST(CryptoTest, Base64UrlMatchesRfc4648AndRoundTrips) {
  const std::pair<std::string, std::string> vectors[] = {
      {"", ""},           {"f", "Zg"},          {"fo", "Zm8"},          {"foo", "Zm9v"},
      {"foob", "Zm9vYg"}, {"fooba", "Zm9vYmE"}, {"foobar", "Zm9vYmFy"}, {"\xfb\xff", "-_8"}};
  for (const auto& [raw, text] : vectors) {
    EXPECT_EQ(Base64UrlEncode(raw), text);
    Result<std::string> back = Base64UrlDecode(text);
    ASSERT_TRUE(back.ok());
    EXPECT_EQ(*back, raw);
  }
  EXPECT_FALSE(Base64UrlDecode("Zm9v+").ok());  // '+' is not in the url alphabet
  EXPECT_FALSE(Base64UrlDecode("Zh").ok());     // non-zero padding bits
  EXPECT_FALSE(Base64UrlDecode("Z").ok());
}

TEST(CryptoTest, HexRoundTripsAndRejectsGarbage) {
  std::string all;
  for (int i = 0; i < 256; ++i) all.push_back(static_cast<char>(i));
  EXPECT_EQ(*HexDecode(HexEncode(all)), all);
  EXPECT_EQ(*HexDecode("ABcd"), "\xab\xcd");
  EXPECT_FALSE(HexDecode("abc").ok());
  EXPECT_FALSE(HexDecode("zz").ok());
  EXPECT_TRUE(IsSha256Hex(Sha256Hex("x")));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'A')));
  EXPECT_FALSE(IsSha256Hex(std::string(63, 'a')));
}

TEST(CryptoTest, AesGcmRoundTripsAndAuthenticatesEverything) {
  const std::string key(32, '\x42');
  Result<std::string> sealed = AesGcmSeal(key, "secret bytes", "aad");
  ASSERT_TRUE(sealed.ok());
  EXPECT_EQ(sealed->size(), kAesGcmNonceSize + 12 + kAesGcmTagSize);
  EXPECT_EQ(*AesGcmOpen(key, *sealed, "aad"), "secret bytes");
  // Fresh nonce per seal.
  EXPECT_NE(*AesGcmSeal(key, "secret bytes", "aad"), *sealed);

  EXPECT_EQ(AesGcmOpen(key, *sealed, "aae").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(AesGcmOpen(std::string(32, '\x43'), *sealed, "aad").status().code(),
            StatusCode::kDataLoss);
  for (size_t i = 0; i < sealed->size(); ++i) {
    std::string flipped = *sealed;
    flipped[i] ^= 1;
    EXPECT_EQ(AesGcmOpen(key, flipped, "aad").status().code(), StatusCode::kDataLoss) << i;
  }
  EXPECT_EQ(AesGcmOpen(key, sealed->substr(0, 20), "aad").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(AesGcmSeal("short", "x", "").status().code(), StatusCode::kInvalidArgument);
}

TEST(CryptoTest, ConstantTimeEquals) {
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
  EXPECT_TRUE(ConstantTimeEquals("", ""));
}

TEST(CryptoTest, RandomBytesDiffer) {
  Result<std::string> a = RandomBytes(32), b = RandomBytes(32);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->size(), 32u);
  EXPECT_NE(*a, *b);
}

}  // namespace
}  // namespace pointmark::storage
