// PCD v0.7 reading and writing: ascii, binary and binary_compressed, packed
// rgb/rgba colors, multi-count fields, and pass-through of other fields.
#include <gtest/gtest.h>

#include <bit>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "core/io/cloud_io.h"
#include "core/io/lzf.h"

namespace pointmark {
namespace {

template <typename T>
void Put(std::string* s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s->append(b, sizeof(T));
}

template <typename T>
T Get(const std::string& s, size_t at) {
  T v;
  std::memcpy(&v, s.data() + at, sizeof(T));
  return v;
}

CloudFile ParseOk(const std::string& bytes) {
  Result<CloudFile> r = CloudFile::Parse(bytes, CloudFormat::kPcd);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) std::abort();
  return std::move(r).value();
}

std::string SerializeOk(const CloudFile& file, const PointCloud& cloud) {
  Result<std::string> r = file.Serialize(cloud);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? *r : std::string();
}

// An LZF stream of literal runs only: valid LZF written without a compressor,
// so the reader is checked against the format rather than against liblzf.
std::string LiteralLzf(const std::string& data) {
  std::string out;
  for (size_t i = 0; i < data.size(); i += 32) {
    const size_t n = std::min<size_t>(32, data.size() - i);
    out += static_cast<char>(n - 1);
    out.append(data, i, n);
  }
  return out;
}

// Points with fields x y z normal_x rgb intensity(U2) hist(F4 x3) label(U4).
struct Sample {
  int n = 0;
  std::vector<float> x, y, z, normal_x;
  std::vector<uint32_t> rgb;
  std::vector<uint16_t> intensity;
  std::vector<float> hist;  // 3 per point
  std::vector<uint32_t> label;
};

constexpr size_t kStride = 4 * 5 + 2 + 12 + 4;

Sample MakeSample(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-5, 5);
  Sample s;
  s.n = n;
  for (int i = 0; i < n; ++i) {
    s.x.push_back(u(rng));
    s.y.push_back(u(rng));
    s.z.push_back(u(rng));
    s.normal_x.push_back(u(rng));
    s.rgb.push_back(rng() & 0x00FFFFFFu);
    s.intensity.push_back(static_cast<uint16_t>(rng()));
    for (int k = 0; k < 3; ++k) s.hist.push_back(u(rng));
    s.label.push_back(rng());
  }
  return s;
}

std::string Header(const Sample& s, const char* data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
         "FIELDS x y z normal_x rgb intensity hist label\nSIZE 4 4 4 4 4 2 4 4\n"
         "TYPE F F F F F U F U\nCOUNT 1 1 1 1 1 1 3 1\nWIDTH " +
         std::to_string(s.n) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(s.n) + "\nDATA " + data + "\n";
}

std::string BinaryRecords(const Sample& s) {
  std::string d;
  for (int i = 0; i < s.n; ++i) {
    Put(&d, s.x[i]);
    Put(&d, s.y[i]);
    Put(&d, s.z[i]);
    Put(&d, s.normal_x[i]);
    Put(&d, std::bit_cast<float>(s.rgb[i]));
    Put(&d, s.intensity[i]);
    for (int k = 0; k < 3; ++k) Put(&d, s.hist[3 * i + k]);
    Put(&d, s.label[i]);
  }
  return d;
}

std::string Columns(const Sample& s) {
  std::string d;
  for (int i = 0; i < s.n; ++i) Put(&d, s.x[i]);
  for (int i = 0; i < s.n; ++i) Put(&d, s.y[i]);
  for (int i = 0; i < s.n; ++i) Put(&d, s.z[i]);
  for (int i = 0; i < s.n; ++i) Put(&d, s.normal_x[i]);
  for (int i = 0; i < s.n; ++i) Put(&d, std::bit_cast<float>(s.rgb[i]));
  for (int i = 0; i < s.n; ++i) Put(&d, s.intensity[i]);
  for (int i = 0; i < s.n; ++i) {
    for (int k = 0; k < 3; ++k) Put(&d, s.hist[3 * i + k]);
  }
  for (int i = 0; i < s.n; ++i) Put(&d, s.label[i]);
  return d;
}

std::string Compressed(const Sample& s) {
  const std::string columns = Columns(s);
  const std::string lzf = LiteralLzf(columns);
  std::string out = Header(s, "binary_compressed");
  Put<uint32_t>(&out, static_cast<uint32_t>(lzf.size()));
  Put<uint32_t>(&out, static_cast<uint32_t>(columns.size()));
  return out + lzf;
}

std::string Printed(float v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string Ascii(const Sample& s) {
  std::string out = Header(s, "ascii");
  for (int i = 0; i < s.n; ++i) {
    out += Printed(s.x[i]) + " " + Printed(s.y[i]) + " " + Printed(s.z[i]) + " " +
           Printed(s.normal_x[i]) + " " + Printed(std::bit_cast<float>(s.rgb[i])) + " " +
           std::to_string(s.intensity[i]);
    for (int k = 0; k < 3; ++k) out += " " + Printed(s.hist[3 * i + k]);
    out += " " + std::to_string(s.label[i]) + "\n";
  }
  return out;
}

void ExpectSampleValues(const Sample& s, const PointCloud& c) {
  ASSERT_EQ(c.size(), s.n);
  ASSERT_TRUE(c.has_colors());
  for (int i = 0; i < s.n; ++i) {
    EXPECT_EQ(c.positions(i, 0), s.x[i]);
    EXPECT_EQ(c.positions(i, 1), s.y[i]);
    EXPECT_EQ(c.positions(i, 2), s.z[i]);
    EXPECT_EQ(c.colors(i, 0), (s.rgb[i] >> 16) & 0xFF);
    EXPECT_EQ(c.colors(i, 1), (s.rgb[i] >> 8) & 0xFF);
    EXPECT_EQ(c.colors(i, 2), s.rgb[i] & 0xFF);
  }
}

TEST(PcdTest, BinaryRoundTripsByteForByte) {
  const Sample s = MakeSample(60, 3);
  const std::string bytes = Header(s, "binary") + BinaryRecords(s);
  const CloudFile file = ParseOk(bytes);
  ExpectSampleValues(s, file.cloud());
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);
}

TEST(PcdTest, BinaryNewPositionsChangeOnlyCoordinateBytes) {
  const Sample s = MakeSample(30, 4);
  const std::string bytes = Header(s, "binary") + BinaryRecords(s);
  const size_t data = Header(s, "binary").size();
  const CloudFile file = ParseOk(bytes);
  PointCloud moved;
  moved.positions = file.cloud().positions * 2.0;
  const std::string out = SerializeOk(file, moved);
  ASSERT_EQ(out.size(), bytes.size());
  for (size_t i = 0; i < out.size(); ++i) {
    if (i >= data && (i - data) % kStride < 12) continue;
    ASSERT_EQ(out[i], bytes[i]) << "byte " << i;
  }
  for (int i = 0; i < s.n; ++i) EXPECT_EQ(Get<float>(out, data + i * kStride + 4), s.y[i] * 2.0f);
}

TEST(PcdTest, CompressedReadsColumnLayoutAndRoundTrips) {
  const Sample s = MakeSample(45, 5);
  const std::string bytes = Compressed(s);
  const CloudFile file = ParseOk(bytes);
  ExpectSampleValues(s, file.cloud());
  // Unchanged values keep the original compressed bytes.
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);

  PointCloud moved = file.cloud();
  moved.positions.col(2).array() -= 1.5;
  moved.colors(0, 1) = 7;
  const std::string out = SerializeOk(file, moved);
  const size_t header = Header(s, "binary_compressed").size();
  ASSERT_EQ(out.substr(0, header), bytes.substr(0, header));
  const uint32_t compressed = Get<uint32_t>(out, header);
  const uint32_t raw = Get<uint32_t>(out, header + 4);
  ASSERT_EQ(out.size(), header + 8 + compressed);
  Result<std::string> columns = LzfDecompress(std::string_view(out).substr(header + 8), raw);
  ASSERT_TRUE(columns.ok()) << columns.status().ToString();
  Sample expected = s;
  for (float& z : expected.z) z -= 1.5f;
  expected.rgb[0] = (expected.rgb[0] & 0xFF00FFu) | (7u << 8);
  EXPECT_EQ(*columns, Columns(expected));
  ExpectSampleValues(expected, ParseOk(out).cloud());
}

TEST(PcdTest, AsciiRoundTripsAndRewritesOnlyChangedTokens) {
  const Sample s = MakeSample(25, 6);
  const std::string bytes = Ascii(s);
  const CloudFile file = ParseOk(bytes);
  ExpectSampleValues(s, file.cloud());
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);

  PointCloud moved = file.cloud();
  moved.positions(3, 0) = 0.1;
  moved.colors.row(4) << 255, 128, 1;
  const std::string out = SerializeOk(file, moved);
  const CloudFile back = ParseOk(out);
  EXPECT_EQ(back.cloud().positions(3, 0), static_cast<double>(0.1f));
  EXPECT_EQ(back.cloud().colors(4, 0), 255);
  EXPECT_EQ(back.cloud().colors(4, 1), 128);
  EXPECT_EQ(back.cloud().colors(4, 2), 1);
  // The other lines are the same text.
  std::vector<std::string> in_lines, out_lines;
  for (const std::string* t : {&bytes, &out}) {
    std::vector<std::string>& lines = t == &bytes ? in_lines : out_lines;
    size_t a = 0;
    while (a < t->size()) {
      const size_t b = t->find('\n', a);
      lines.push_back(t->substr(a, b - a));
      a = b + 1;
    }
  }
  ASSERT_EQ(in_lines.size(), out_lines.size());
  size_t differing = 0;
  for (size_t i = 0; i < in_lines.size(); ++i) differing += in_lines[i] != out_lines[i];
  EXPECT_EQ(differing, 2u);
}

TEST(PcdTest, ThreeModesGiveTheSameCloud) {
  const Sample s = MakeSample(20, 8);
  const PointCloud a = ParseOk(Ascii(s)).cloud();
  const PointCloud b = ParseOk(Header(s, "binary") + BinaryRecords(s)).cloud();
  const PointCloud c = ParseOk(Compressed(s)).cloud();
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(b.positions, c.positions);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(b.colors, c.colors);
}

TEST(PcdTest, RgbaKeepsAlphaAndIntegerRgbWorks) {
  std::string bytes =
      "VERSION .7\nFIELDS x y z rgba\nSIZE 8 8 8 4\nTYPE F F F U\nWIDTH 2\nHEIGHT 1\nPOINTS "
      "2\nDATA binary\n";
  for (int i = 0; i < 2; ++i) {
    Put<double>(&bytes, 1.0 / 3 + i);
    Put<double>(&bytes, 2.0);
    Put<double>(&bytes, -1e-17);
    Put<uint32_t>(&bytes, 0x80102030u + i);
  }
  const CloudFile file = ParseOk(bytes);
  EXPECT_EQ(file.cloud().positions(1, 0), 1.0 / 3 + 1);
  EXPECT_EQ(file.cloud().colors(0, 0), 0x10);
  EXPECT_EQ(file.cloud().colors(1, 2), 0x31);
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);
  PointCloud c = file.cloud();
  c.colors.row(1) << 1, 2, 300;
  c.positions(0, 2) = 1e-300;  // double coordinates stay double
  const std::string out = SerializeOk(file, c);
  const size_t data = bytes.size() - 2 * 28;
  EXPECT_EQ(Get<uint32_t>(out, data + 28 + 24), 0x800102FFu);
  EXPECT_EQ(Get<double>(out, data + 16), 1e-300);
}

TEST(PcdTest, AsciiPackedFloatRgbIncludingSubnormals) {
  // 0x00RRGGBB as a float is subnormal for every color below 0x800000.
  const uint32_t colors[] = {0x00FF0000u, 0x000000FFu, 0x007F7F7Fu, 0u};
  std::string bytes =
      "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
      "WIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n";
  for (int i = 0; i < 4; ++i) {
    bytes += std::to_string(i) + " 0 0 " + Printed(std::bit_cast<float>(colors[i])) + "\n";
  }
  const CloudFile file = ParseOk(bytes);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(file.cloud().colors(i, 0), (colors[i] >> 16) & 0xFF) << i;
    EXPECT_EQ(file.cloud().colors(i, 2), colors[i] & 0xFF) << i;
  }
  PointCloud c = file.cloud();
  c.colors.row(3) << 1, 2, 3;
  const CloudFile back = ParseOk(SerializeOk(file, c));
  EXPECT_EQ(back.cloud().colors(3, 0), 1);
  EXPECT_EQ(back.cloud().colors(3, 1), 2);
  EXPECT_EQ(back.cloud().colors(3, 2), 3);
  EXPECT_EQ(back.cloud().colors.topRows(3), file.cloud().colors.topRows(3));
}

TEST(PcdTest, OrganizedCloudAndDescribe) {
  std::string bytes =
      "VERSION 0.7\nFIELDS x y z _\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 4\n"
      "WIDTH 3\nHEIGHT 2\nPOINTS 6\nDATA binary\n";
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 3; ++j) Put<float>(&bytes, static_cast<float>(i * 3 + j));
    Put<uint32_t>(&bytes, 0xDEADBEEFu);
  }
  const CloudFile file = ParseOk(bytes);
  EXPECT_EQ(file.cloud().positions(5, 2), 17);
  EXPECT_FALSE(file.cloud().has_colors());
  EXPECT_EQ(file.Describe(), "pcd binary, 6 points (x y z _), organized 3x2");
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);
}

// Found by the pcd fuzz target: a uint64 coordinate of 2^64 - 1 read as the
// double 2^64, which fits no uint64, so the file parsed but could not be
// written back (Serialize refused its own positions after a whole Embed).
// 64-bit integer coordinates of magnitude 2^53 or more are now refused at
// parse, in binary and ascii alike (ascii 2^53 + 1 would read as 2^53);
// 2^53 - 1 is exact and round-trips.
TEST(PcdTest, RegressionWideIntegerCoordinateBeyondTwoTo53IsRefusedAtParse) {
  const std::string header =
      "VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F U\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
      "POINTS 2\nDATA ";
  std::string binary = header + "binary\n";
  for (uint64_t z : {uint64_t{7}, ~uint64_t{0}}) {
    Put(&binary, 1.0);
    Put(&binary, 2.0);
    Put(&binary, z);
  }
  Result<CloudFile> r = CloudFile::Parse(binary, CloudFormat::kPcd);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("point 1: z = "), std::string::npos) << r.status().ToString();
  EXPECT_NE(r.status().message().find("uint64 field is not below 2^53"), std::string::npos);

  r = CloudFile::Parse(header + "ascii\n1 2 7\n1 2 9007199254740993\n", CloudFormat::kPcd);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("line 11: point 1: z = 9007199254740992"), std::string::npos)
      << r.status().ToString();

  const CloudFile exact = ParseOk(header + "ascii\n1 2 7\n1 2 9007199254740991\n");
  EXPECT_EQ(exact.cloud().positions(1, 2), 9007199254740991.0);
  const std::string again = SerializeOk(exact, exact.cloud());
  EXPECT_EQ(ParseOk(again).cloud().positions, exact.cloud().positions);
}

TEST(PcdTest, NewCloudIsBinaryWithPackedRgb) {
  PointCloud c;
  c.positions.resize(3, 3);
  c.positions << 1, 2, 3, 4, 5, 6, 0.1, 0.2, 0.3;
  c.colors.resize(3, 3);
  c.colors << 255, 0, 0, 0, 255, 0, 1, 2, 3;
  Result<std::string> bytes = SerializeNewCloud(c, CloudFormat::kPcd);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_NE(bytes->find("DATA binary\n"), std::string::npos);
  const CloudFile back = ParseOk(*bytes);
  EXPECT_EQ(back.cloud().positions(2, 0), static_cast<double>(0.1f));
  EXPECT_EQ(back.cloud().colors, c.colors);
}

}  // namespace
}  // namespace pointmark
