#include "evidence/views.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

namespace pointmark::evidence {
namespace {

using nlohmann::json;

Views SampleViews() {
  Views v;
  v.bbox_min = {-1.0, 2.0, 10.0};
  v.bbox_max = {3.0, 2.5, 30.0};
  for (int i = 0; i < 50; ++i) {
    const float t = i / 49.0f;
    v.original.push_back({-1.0f + 4.0f * t, 2.0f + 0.5f * t * t, 10.0f + 20.0f * (1 - t)});
  }
  for (int i = 0; i < 20; ++i) {
    const float t = i / 19.0f;
    v.suspect.push_back({-1.0f + 4.0f * t * t, 2.25f, 10.0f + 20.0f * t});
    if (i % 5 == 0) {
      v.suspect_evidence.push_back(std::nullopt);
    } else {
      v.suspect_evidence.push_back(-3.0f + 0.8f * i);  // within +-12.7
    }
  }
  return v;
}

void ExpectNear(const std::vector<std::array<float, 3>>& got,
                const std::vector<std::array<float, 3>>& want, const Views& box) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < got.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const double step = (box.bbox_max[a] - box.bbox_min[a]) / 65535.0;
      EXPECT_NEAR(got[i][a], want[i][a], step / 2 + 1e-5) << "point " << i << " axis " << a;
    }
  }
}

TEST(ViewsTest, RoundTripIsWithinTheQuantization) {
  const Views v = SampleViews();
  Result<json> doc = EncodeViews(v);
  ASSERT_TRUE(doc.ok()) << doc.status().ToString();
  Result<Views> back = DecodeViews(*doc);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->bbox_min, v.bbox_min);
  EXPECT_EQ(back->bbox_max, v.bbox_max);
  ExpectNear(back->original, v.original, v);
  ExpectNear(back->suspect, v.suspect, v);
  ASSERT_EQ(back->suspect_evidence.size(), v.suspect_evidence.size());
  for (size_t i = 0; i < v.suspect_evidence.size(); ++i) {
    ASSERT_EQ(back->suspect_evidence[i].has_value(), v.suspect_evidence[i].has_value()) << i;
    if (v.suspect_evidence[i]) {
      EXPECT_NEAR(*back->suspect_evidence[i], *v.suspect_evidence[i], 0.05 + 1e-6) << i;
    }
  }
}

TEST(ViewsTest, EncodingIsTheDocumentedBytes) {
  Views v;
  v.bbox_min = {0, 0, 0};
  v.bbox_max = {1, 2, 4};
  v.suspect = {{1.0f, 1.0f, 0.0f}};   // (65535, 32768, 0)
  v.suspect_evidence = {12.345f};     // 123
  v.original = {{0.5f, 2.0f, 4.0f}};  // (32768, 65535, 65535)
  Result<json> doc = EncodeViews(v);
  ASSERT_TRUE(doc.ok());
  // little-endian uint16: ff ff 00 80 00 00 -> "//8AgAAA"
  EXPECT_EQ((*doc)["suspect"], "//8AgAAA");
  EXPECT_EQ((*doc)["original"], "AID/////");      // 00 80 ff ff ff ff
  EXPECT_EQ((*doc)["suspect_evidence"], "ew==");  // 0x7b
}

TEST(ViewsTest, ValuesOutsideTheBoxAndEvidenceAreClamped) {
  Views v;
  v.bbox_min = {0, 0, 0};
  v.bbox_max = {1, 1, 1};
  v.suspect = {{-5.0f, 0.5f, 9.0f}, {0, 0, 0}, {0, 0, 0}};
  v.suspect_evidence = {40.0f, -40.0f, std::nullopt};
  Result<Views> back = DecodeViews(*EncodeViews(v));
  ASSERT_TRUE(back.ok());
  EXPECT_FLOAT_EQ(back->suspect[0][0], 0.0f);
  EXPECT_FLOAT_EQ(back->suspect[0][2], 1.0f);
  EXPECT_FLOAT_EQ(*back->suspect_evidence[0], 12.7f);
  EXPECT_FLOAT_EQ(*back->suspect_evidence[1], -12.7f);
  EXPECT_FALSE(back->suspect_evidence[2].has_value());
}

TEST(ViewsTest, ZeroExtentAxisEncodesAsZeroAndDecodesToTheBound) {
  Views v;
  v.bbox_min = {0, 5, 0};
  v.bbox_max = {1, 5, 1};  // a flat cloud: y has no extent
  v.original = {{0.25f, 5.0f, 0.75f}, {1.0f, 5.0f, 0.0f}};
  Result<json> doc = EncodeViews(v);
  ASSERT_TRUE(doc.ok());
  Result<Views> back = DecodeViews(*doc);
  ASSERT_TRUE(back.ok());
  for (const auto& p : back->original) EXPECT_EQ(p[1], 5.0f);
  EXPECT_NEAR(back->original[0][0], 0.25f, 1e-4);
  EXPECT_NEAR(back->original[0][2], 0.75f, 1e-4);
}

TEST(ViewsTest, EncodeRefusesMismatchedEvidenceAndNonFiniteBounds) {
  Views v = SampleViews();
  v.suspect_evidence.pop_back();
  Result<json> r = EncodeViews(v);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("suspect_evidence"), std::string::npos);

  Views w = SampleViews();
  w.bbox_max[2] = std::nan("");
  EXPECT_EQ(EncodeViews(w).status().code(), StatusCode::kInvalidArgument);
}

// Decodes `doc` and expects kInvalidArgument whose message names `key`.
void ExpectRefused(const json& doc, const std::string& key) {
  Result<Views> r = DecodeViews(doc);
  ASSERT_FALSE(r.ok()) << "accepted a doc with bad " << key;
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find(key), std::string::npos) << r.status().message();
}

TEST(ViewsTest, DecodeRefusesBadInputNamingTheKey) {
  const json good = *EncodeViews(SampleViews());
  ASSERT_TRUE(DecodeViews(good).ok());
  for (const char* key : {"bbox_min", "bbox_max", "original", "suspect", "suspect_evidence"}) {
    json missing = good;
    missing.erase(key);
    ExpectRefused(missing, key);
  }
  json bad = good;
  bad["original"] = "AAA*AAAA";  // a character outside the alphabet
  ExpectRefused(bad, "original");
  bad = good;
  bad["suspect"] = "AAAAA";  // not a whole number of quads
  ExpectRefused(bad, "suspect");
  bad = good;
  bad["suspect_evidence"] = "A=AA";  // padding in the middle
  ExpectRefused(bad, "suspect_evidence");
  bad = good;
  bad["original"] = "AAAAAAAA";  // 6 bytes: one point - fine
  EXPECT_TRUE(DecodeViews(bad).ok());
  bad["original"] = "AAAAAAA=";  // 5 bytes: not whole points
  ExpectRefused(bad, "original");
  bad = good;
  bad["suspect"] = "AAAAAAAA";  // one point, but 20 evidence values
  ExpectRefused(bad, "suspect_evidence");
  bad = good;
  bad["bbox_min"] = json::array({0, 1});
  ExpectRefused(bad, "bbox_min");
  bad = good;
  bad["bbox_max"] = json::array({0, "1", 2});
  ExpectRefused(bad, "bbox_max");
  bad = good;
  bad["original"] = 17;
  ExpectRefused(bad, "original");
  EXPECT_EQ(DecodeViews(json::array()).status().code(), StatusCode::kInvalidArgument);
}

TEST(ViewsTest, EmptyCloudsRoundTrip) {
  Views v;
  v.bbox_max = {1, 1, 1};
  Result<json> doc = EncodeViews(v);
  ASSERT_TRUE(doc.ok());
  EXPECT_EQ((*doc)["original"], "");
  Result<Views> back = DecodeViews(*doc);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->original.empty());
  EXPECT_TRUE(back->suspect_evidence.empty());
}

TEST(ViewsTest, SampleIndicesAreDeterministicBoundedAndCoverTheRange) {
  EXPECT_TRUE(SampleIndices(0, 10).empty());
  EXPECT_TRUE(SampleIndices(10, 0).empty());
  EXPECT_EQ(SampleIndices(3, 10), (std::vector<size_t>{0, 1, 2}));
  EXPECT_EQ(SampleIndices(10, 4), (std::vector<size_t>{0, 3, 6, 9}));
  for (size_t n : {1u, 7u, 999u, 1000u, 1001u, 123457u}) {
    for (size_t max : {1u, 2u, 100u, 1000u}) {
      const std::vector<size_t> s = SampleIndices(n, max);
      EXPECT_EQ(s, SampleIndices(n, max));
      ASSERT_FALSE(s.empty());
      EXPECT_LE(s.size(), max) << n << " " << max;
      EXPECT_EQ(s.front(), 0u);
      const size_t stride = s.size() > 1 ? s[1] - s[0] : n;
      for (size_t i = 1; i < s.size(); ++i) EXPECT_EQ(s[i] - s[i - 1], stride);
      EXPECT_LT(s.back(), n);
      EXPECT_GE(s.back() + stride, n) << "the tail of the range is not sampled";
      if (n <= max) {
        EXPECT_EQ(s.size(), n);
      }
    }
  }
}

}  // namespace
}  // namespace pointmark::evidence
