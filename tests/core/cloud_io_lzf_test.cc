// The LZF wrapper: hand-assembled streams (literal runs, short and long
// back-references), round trips, and refusal of corrupt or oversized input.
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "core/io/lzf.h"

namespace pointmark {
namespace {

TEST(LzfTest, DecodesHandAssembledStream) {
  // Literal "abc"; short back-reference (length 4, distance 3); long
  // back-reference (length 2 + 7 + 1 = 10, distance 1); literal "Z".
  const std::string stream(
      "\x02"
      "abc"
      "\x40\x02"
      "\xE0\x01\x00"
      "\x00Z",
      11);
  Result<std::string> out = LzfDecompress(stream, 3 + 4 + 10 + 1);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(*out, "abcabca" + std::string(10, 'a') + "Z");
}

TEST(LzfTest, RoundTripsVariedData) {
  std::mt19937 rng(9);
  for (size_t n : {1u, 31u, 32u, 33u, 1000u, 100000u}) {
    std::string data(n, '\0');
    for (size_t i = 0; i < n; ++i) data[i] = static_cast<char>(i % 7 == 0 ? rng() : i % 13);
    Result<std::string> packed = LzfCompress(data);
    ASSERT_TRUE(packed.ok());
    Result<std::string> back = LzfDecompress(*packed, n);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(*back, data);
  }
  // Incompressible data stays within the capacity the wrapper allows.
  std::string noise(5000, '\0');
  for (char& c : noise) c = static_cast<char>(rng());
  Result<std::string> packed = LzfCompress(noise);
  ASSERT_TRUE(packed.ok());
  EXPECT_EQ(*LzfDecompress(*packed, noise.size()), noise);
}

TEST(LzfTest, RefusesWrongSizesAndCorruptStreams) {
  const std::string stream(
      "\x02"
      "abc",
      4);
  EXPECT_EQ(LzfDecompress(stream, 4).status().code(),
            StatusCode::kInvalidArgument);  // decodes to 3
  EXPECT_EQ(LzfDecompress(stream, 2).status().code(), StatusCode::kInvalidArgument);  // too small
  EXPECT_EQ(LzfDecompress("", 5).status().code(), StatusCode::kInvalidArgument);
  // Literal run longer than the stream.
  EXPECT_EQ(LzfDecompress(std::string("\x1f"
                                      "ab",
                                      3),
                          32)
                .status()
                .code(),
            StatusCode::kInvalidArgument);
  // Back-reference before the start of the output.
  EXPECT_EQ(LzfDecompress(std::string("\x00"
                                      "a"
                                      "\x20\x05",
                                      4),
                          4)
                .status()
                .code(),
            StatusCode::kInvalidArgument);
  // A size no stream of this length can reach is refused before allocating.
  Result<std::string> huge = LzfDecompress(std::string(10, '\x1f'), 4000000000u);
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.status().message().find("cannot decode"), std::string::npos);
  EXPECT_TRUE(LzfDecompress("", 0).ok());
}

}  // namespace
}  // namespace pointmark
