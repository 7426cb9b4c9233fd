// PLY reading and writing: every encoding and scalar type, pass-through of
// everything besides x y z, colors, lists, CRLF, and the bunny fixture.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/io/cloud_io.h"

namespace pointmark {
namespace {

// Test-side encoder, written independently of the reader.
template <typename T>
void Put(std::string* s, T v, bool big_endian) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  s->append(b, sizeof(T));
}

template <typename T>
T Get(const std::string& s, size_t at, bool big_endian) {
  char b[sizeof(T)];
  std::memcpy(b, s.data() + at, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

CloudFile ParseOk(const std::string& bytes, CloudFormat format = CloudFormat::kPly) {
  Result<CloudFile> r = CloudFile::Parse(bytes, format);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) std::abort();
  return std::move(r).value();
}

std::string SerializeOk(const CloudFile& file, const PointCloud& cloud) {
  Result<std::string> r = file.Serialize(cloud);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? *r : std::string();
}

// A vertex element with normals, colors and intensity, and a face element.
struct RichPly {
  std::string bytes;
  size_t body = 0;     // offset of the first vertex record
  size_t stride = 31;  // 6 floats, 3 uchar, 1 float
  std::vector<float> x, y, z, nx;
  std::vector<uint8_t> r, g, b;
  size_t face_offset = 0;
};

RichPly MakeRichPly(int n, bool big_endian, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-2, 2);
  RichPly p;
  p.bytes =
      std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
      " 1.0\ncomment generated\nobj_info rich test\nelement vertex " + std::to_string(n) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float intensity\n"
      "element face 2\nproperty list uchar int vertex_indices\nend_header\n";
  p.body = p.bytes.size();
  for (int i = 0; i < n; ++i) {
    p.x.push_back(u(rng));
    p.y.push_back(u(rng));
    p.z.push_back(u(rng));
    p.nx.push_back(u(rng));
    p.r.push_back(static_cast<uint8_t>(rng()));
    p.g.push_back(static_cast<uint8_t>(rng()));
    p.b.push_back(static_cast<uint8_t>(rng()));
    for (float v : {p.x[i], p.y[i], p.z[i], p.nx[i], u(rng), u(rng)}) Put(&p.bytes, v, big_endian);
    for (uint8_t c : {p.r[i], p.g[i], p.b[i]}) Put(&p.bytes, c, big_endian);
    Put(&p.bytes, u(rng), big_endian);
  }
  p.face_offset = p.bytes.size();
  Put<uint8_t>(&p.bytes, 3, big_endian);
  for (int v : {0, 1, 2}) Put<int32_t>(&p.bytes, v, big_endian);
  Put<uint8_t>(&p.bytes, 4, big_endian);
  for (int v : {3, 2, 1, 0}) Put<int32_t>(&p.bytes, v, big_endian);
  return p;
}

class PlyBinaryTest : public testing::TestWithParam<bool> {};

TEST_P(PlyBinaryTest, ReadsValuesAndRoundTripsByteForByte) {
  const bool big = GetParam();
  const RichPly p = MakeRichPly(50, big, 7);
  const CloudFile file = ParseOk(p.bytes);
  const PointCloud& c = file.cloud();
  ASSERT_EQ(c.size(), 50);
  ASSERT_TRUE(c.has_colors());
  for (int i = 0; i < 50; ++i) {
    EXPECT_EQ(c.positions(i, 0), p.x[i]);
    EXPECT_EQ(c.positions(i, 1), p.y[i]);
    EXPECT_EQ(c.positions(i, 2), p.z[i]);
    EXPECT_EQ(c.colors(i, 0), p.r[i]);
    EXPECT_EQ(c.colors(i, 1), p.g[i]);
    EXPECT_EQ(c.colors(i, 2), p.b[i]);
  }
  EXPECT_EQ(SerializeOk(file, c), p.bytes);
}

TEST_P(PlyBinaryTest, NewPositionsChangeOnlyCoordinateBytes) {
  const bool big = GetParam();
  const RichPly p = MakeRichPly(40, big, 11);
  const CloudFile file = ParseOk(p.bytes);
  PointCloud moved;
  moved.positions = file.cloud().positions.array() + 0.125;
  const std::string out = SerializeOk(file, moved);
  ASSERT_EQ(out.size(), p.bytes.size());
  for (size_t i = 0; i < out.size(); ++i) {
    const bool in_vertex = i >= p.body && i < p.face_offset;
    const bool is_xyz = in_vertex && (i - p.body) % p.stride < 12;
    if (!is_xyz) {
      ASSERT_EQ(out[i], p.bytes[i]) << "byte " << i;
    }
  }
  for (int v = 0; v < 40; ++v) {
    EXPECT_EQ(Get<float>(out, p.body + v * p.stride, big), p.x[v] + 0.125f);
    EXPECT_EQ(Get<float>(out, p.body + v * p.stride + 8, big), p.z[v] + 0.125f);
    EXPECT_EQ(Get<float>(out, p.body + v * p.stride + 12, big), p.nx[v]);
  }
  // Colors are kept when the replacement has none.
  EXPECT_EQ(ParseOk(out).cloud().colors, file.cloud().colors);
}

INSTANTIATE_TEST_SUITE_P(Endianness, PlyBinaryTest, testing::Values(false, true),
                         [](const auto& info) {
                           return info.param ? "BigEndian" : "LittleEndian";
                         });

TEST(PlyTest, ReplacedColorsAreRoundedAndClamped) {
  const RichPly p = MakeRichPly(3, false, 5);
  const CloudFile file = ParseOk(p.bytes);
  PointCloud c = file.cloud();
  c.colors.row(0) << 300, -5, 12.6;
  c.colors.row(1) << 0.4, 254.5, 128;
  const std::string out = SerializeOk(file, c);
  const PointCloud back = ParseOk(out).cloud();
  EXPECT_EQ(back.colors(0, 0), 255);
  EXPECT_EQ(back.colors(0, 1), 0);
  EXPECT_EQ(back.colors(0, 2), 13);
  EXPECT_EQ(back.colors(1, 0), 0);
  EXPECT_EQ(back.colors(1, 1), 255);  // round half away from zero
  EXPECT_EQ(back.colors(1, 2), 128);
  EXPECT_EQ(back.colors.row(2), file.cloud().colors.row(2));
  EXPECT_EQ(back.positions, file.cloud().positions);
}

TEST(PlyTest, FloatColorsAndAlternativeNames) {
  for (const char* names : {"red green blue", "r g b", "diffuse_red diffuse_green diffuse_blue"}) {
    std::string n1, n2, n3;
    std::istringstream(names) >> n1 >> n2 >> n3;
    std::string bytes =
        "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
        "property float y\nproperty float z\nproperty float " +
        n1 + "\nproperty float " + n2 + "\nproperty float " + n3 + "\nend_header\n";
    for (float v : {1.f, 2.f, 3.f, 0.25f, 0.5f, 0.75f, 4.f, 5.f, 6.f, 1.f, 0.f, 0.125f})
      Put(&bytes, v, false);
    const CloudFile file = ParseOk(bytes);
    ASSERT_TRUE(file.cloud().has_colors()) << names;
    EXPECT_EQ(file.cloud().colors(0, 1), 0.5);
    EXPECT_EQ(file.cloud().colors(1, 2), 0.125);
    PointCloud c = file.cloud();
    c.colors(0, 0) = 0.1;
    const PointCloud back = ParseOk(SerializeOk(file, c)).cloud();
    EXPECT_EQ(back.colors(0, 0), static_cast<double>(0.1f));
    EXPECT_EQ(back.colors(1, 2), 0.125);
  }
}

TEST(PlyTest, NoColorsWithoutAllThreeChannels) {
  std::string bytes =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nproperty uchar green\nend_header\n1 2 3 4 5\n";
  EXPECT_FALSE(ParseOk(bytes).cloud().has_colors());
}

// One type for coordinates and an extra property; values in range of the type.
struct TypeCase {
  const char* name;
  bool is_float;
  bool is_signed;
};

class PlyTypeTest : public testing::TestWithParam<TypeCase> {};

template <typename T>
void PutAs(std::string* s, double v, bool big) {
  Put<T>(s, static_cast<T>(v), big);
}

void PutTyped(std::string* s, const std::string& type, double v, bool big) {
  if (type == "char" || type == "int8") return PutAs<int8_t>(s, v, big);
  if (type == "uchar" || type == "uint8") return PutAs<uint8_t>(s, v, big);
  if (type == "short" || type == "int16") return PutAs<int16_t>(s, v, big);
  if (type == "ushort" || type == "uint16") return PutAs<uint16_t>(s, v, big);
  if (type == "int" || type == "int32") return PutAs<int32_t>(s, v, big);
  if (type == "uint" || type == "uint32") return PutAs<uint32_t>(s, v, big);
  if (type == "float" || type == "float32") return PutAs<float>(s, v, big);
  return PutAs<double>(s, v, big);
}

TEST_P(PlyTypeTest, EveryEncodingReadsAndWritesTheType) {
  const TypeCase tc = GetParam();
  const std::string type = tc.name;
  const bool is_double = type == "double" || type == "float64";
  // Exactly representable in every type of the class.
  const std::vector<double> values = tc.is_signed
                                         ? std::vector<double>{-100, 7, 99, 0, -1, 100, 5, 6, 42}
                                         : std::vector<double>{100, 7, 99, 0, 1, 100, 5, 6, 42};
  for (const char* encoding : {"ascii", "binary_little_endian", "binary_big_endian"}) {
    const bool ascii = std::string(encoding) == "ascii";
    const bool big = std::string(encoding) == "binary_big_endian";
    std::string bytes = std::string("ply\nformat ") + encoding +
                        " 1.0\nelement vertex 3\nproperty " + type + " x\nproperty " + type +
                        " extra\nproperty " + type + " y\nproperty " + type + " z\nend_header\n";
    for (int v = 0; v < 3; ++v) {
      const double row[4] = {values[3 * v], values[3 * v] + 1, values[3 * v + 1],
                             values[3 * v + 2]};
      for (int k = 0; k < 4; ++k) {
        if (ascii) {
          bytes += std::to_string(static_cast<int>(row[k])) + (k == 3 ? "\n" : " ");
        } else {
          PutTyped(&bytes, type, row[k], big);
        }
      }
    }
    SCOPED_TRACE(type + " " + encoding);
    const CloudFile file = ParseOk(bytes);
    for (int v = 0; v < 3; ++v) {
      for (int j = 0; j < 3; ++j) EXPECT_EQ(file.cloud().positions(v, j), values[3 * v + j]);
    }
    EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);

    PointCloud moved = file.cloud();
    moved.positions(0, 0) += 0.6;    // integers round up, floats keep the fraction
    moved.positions(1, 1) -= 0.375;  // exact in float
    moved.positions(2, 2) += 1e-9;   // survives only in double
    const std::string out = SerializeOk(file, moved);
    const CloudFile back = ParseOk(out);
    if (!tc.is_float) {
      EXPECT_EQ(back.cloud().positions(0, 0), values[0] + 1);
      EXPECT_EQ(back.cloud().positions(1, 1), values[4]);  // -0.375 rounds back
      EXPECT_EQ(back.cloud().positions(2, 2), values[8]);
    } else if (!is_double) {
      EXPECT_EQ(back.cloud().positions(0, 0),
                static_cast<double>(static_cast<float>(values[0] + 0.6)));
      EXPECT_EQ(back.cloud().positions(1, 1), values[4] - 0.375);
      EXPECT_EQ(back.cloud().positions(2, 2), values[8]);
    } else {
      EXPECT_EQ(back.cloud().positions(0, 0), values[0] + 0.6);
      EXPECT_EQ(back.cloud().positions(2, 2), values[8] + 1e-9);
    }
    // The extra property of the same type is untouched.
    if (!ascii) {
      EXPECT_EQ(out.size(), bytes.size());
    }
    EXPECT_NE(out.find("property " + type + " extra"), std::string::npos);
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllTypes, PlyTypeTest,
    testing::Values(TypeCase{"char", false, true}, TypeCase{"int8", false, true},
                    TypeCase{"uchar", false, false}, TypeCase{"uint8", false, false},
                    TypeCase{"short", false, true}, TypeCase{"int16", false, true},
                    TypeCase{"ushort", false, false}, TypeCase{"uint16", false, false},
                    TypeCase{"int", false, true}, TypeCase{"int32", false, true},
                    TypeCase{"uint", false, false}, TypeCase{"uint32", false, false},
                    TypeCase{"float", true, true}, TypeCase{"float32", true, true},
                    TypeCase{"double", true, true}, TypeCase{"float64", true, true}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(PlyTest, IntegerCoordinateOutOfRangeIsAnError) {
  const std::string bytes =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty uchar y\nproperty uchar "
      "z\n"
      "end_header\n1 2 3\n";
  const CloudFile file = ParseOk(bytes);
  PointCloud c = file.cloud();
  c.positions(0, 1) = 300;
  Result<std::string> out = file.Serialize(c);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(out.status().message().find("point 0"), std::string::npos) << out.status().message();
}

TEST(PlyTest, ListsInTheVertexElementAndFacesAreCarriedThrough) {
  for (bool big : {false, true}) {
    std::string bytes =
        std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
        " 1.0\nelement vertex 3\nproperty list ushort short neighbours\nproperty double x\n"
        "property double y\nproperty list uint8 float32 weights\nproperty double z\n"
        "element face 1\nproperty list uchar uint vertex_indices\nproperty uchar flags\n"
        "end_header\n";
    std::vector<size_t> x_at;
    for (int v = 0; v < 3; ++v) {
      Put<uint16_t>(&bytes, static_cast<uint16_t>(v), big);  // v neighbours
      for (int k = 0; k < v; ++k) Put<int16_t>(&bytes, static_cast<int16_t>(k - 7), big);
      x_at.push_back(bytes.size());
      Put<double>(&bytes, 0.1 * v, big);
      Put<double>(&bytes, -0.2 * v, big);
      Put<uint8_t>(&bytes, 2, big);
      Put<float>(&bytes, 1.5f, big);
      Put<float>(&bytes, -2.5f, big);
      Put<double>(&bytes, 1e-300 * v, big);
    }
    Put<uint8_t>(&bytes, 3, big);
    for (uint32_t i : {2u, 1u, 0u}) Put<uint32_t>(&bytes, i, big);
    Put<uint8_t>(&bytes, 9, big);
    const CloudFile file = ParseOk(bytes);
    EXPECT_EQ(file.cloud().positions(2, 0), 0.2);
    EXPECT_EQ(file.cloud().positions(2, 1), -0.4);
    EXPECT_EQ(file.cloud().positions(2, 2), 2e-300);
    EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);
    PointCloud moved = file.cloud();
    moved.positions.array() *= 3.0;
    const std::string out = SerializeOk(file, moved);
    ASSERT_EQ(out.size(), bytes.size());
    for (int v = 0; v < 3; ++v) EXPECT_EQ(Get<double>(out, x_at[v], big), 0.1 * v * 3.0);
    size_t differing = 0;
    for (size_t i = 0; i < out.size(); ++i) differing += out[i] != bytes[i];
    EXPECT_GT(differing, 0u);
    // Everything outside the coordinates (lists, faces, flags) is identical.
    std::string masked_in = bytes, masked_out = out;
    for (size_t at : x_at) {
      for (size_t k : {0, 8}) {
        std::fill_n(masked_in.begin() + at + k, 8, 0);
        std::fill_n(masked_out.begin() + at + k, 8, 0);
      }
      std::fill_n(masked_in.begin() + at + 16 + 9, 8, 0);
      std::fill_n(masked_out.begin() + at + 16 + 9, 8, 0);
    }
    EXPECT_EQ(masked_in, masked_out);
    EXPECT_NE(file.Describe().find("1 other element"), std::string::npos) << file.Describe();
  }
}

TEST(PlyTest, AsciiWithListsCrlfAndComments) {
  const std::string bytes =
      "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info scanner 3\r\nelement vertex "
      "3\r\n"
      "property float x\r\nproperty float y\r\nproperty float z\r\nproperty list uchar int idx\r\n"
      "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0.5 1.000 -2e-3 2 7 8 10 20 30\r\n"
      "+1.25\t2 3 0 255 0 1\r\n"
      "1e2 .5 -0 1 4 1 2 3\r\n"
      "3 0 1 2\r\n";
  const CloudFile file = ParseOk(bytes);
  const PointCloud& c = file.cloud();
  EXPECT_EQ(c.positions(0, 2), static_cast<double>(-2e-3f));
  EXPECT_EQ(c.positions(1, 0), 1.25);
  EXPECT_EQ(c.positions(2, 0), 100);
  EXPECT_EQ(c.colors(0, 0), 10);
  EXPECT_EQ(c.colors(1, 1), 0);
  EXPECT_EQ(c.colors(2, 2), 3);
  EXPECT_EQ(SerializeOk(file, c), bytes);

  PointCloud moved = c;
  moved.positions(0, 0) = 0.1234567891;  // needs 9 digits as a float
  moved.positions(2, 1) = -3.75;
  moved.colors(1, 0) = 17;
  const std::string out = SerializeOk(file, moved);
  const CloudFile back = ParseOk(out);
  EXPECT_EQ(back.cloud().positions(0, 0), static_cast<double>(0.1234567891f));
  EXPECT_EQ(back.cloud().positions(2, 1), -3.75);
  EXPECT_EQ(back.cloud().colors(1, 0), 17);
  for (Eigen::Index v = 0; v < 3; ++v) {
    for (int j = 0; j < 3; ++j) {
      if ((v == 0 && j == 0) || (v == 2 && j == 1)) continue;
      EXPECT_EQ(back.cloud().positions(v, j), c.positions(v, j));
    }
  }
  // Header, line ends, unchanged tokens, lists and faces keep their text.
  EXPECT_EQ(out.substr(0, out.find("end_header")), bytes.substr(0, bytes.find("end_header")));
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), std::count(bytes.begin(), bytes.end(), '\n'));
  EXPECT_EQ(std::count(out.begin(), out.end(), '\r'), std::count(bytes.begin(), bytes.end(), '\r'));
  EXPECT_NE(out.find("1.000 -2e-3 2 7 8 10 20 30\r\n"), std::string::npos) << out;
  EXPECT_NE(out.find("+1.25\t2 3 0 17 0 1\r\n"), std::string::npos) << out;
  EXPECT_NE(out.find("\r\n3 0 1 2\r\n"), std::string::npos) << out;
}

TEST(PlyTest, CrlfHeaderWithBinaryBody) {
  std::string bytes =
      "ply\r\nformat binary_little_endian 1.0\r\nelement vertex 1\r\nproperty float x\r\n"
      "property float y\r\nproperty float z\r\nend_header\r\n";
  // Body bytes that look like line ends must not confuse the reader.
  for (float v : {1.0f, 2.0f, 3.0f}) Put(&bytes, v, false);
  const CloudFile file = ParseOk(bytes);
  EXPECT_EQ(file.cloud().positions(0, 2), 3.0);
  EXPECT_EQ(SerializeOk(file, file.cloud()), bytes);
}

TEST(PlyTest, DescribeNamesEncodingCountAndProperties) {
  const RichPly p = MakeRichPly(4, false, 1);
  EXPECT_EQ(ParseOk(p.bytes).Describe(),
            "ply binary_little_endian, 4 vertices (x y z nx ny nz red green blue intensity), "
            "1 other element");
}

TEST(PlyTest, NewCloudIsBinaryFloatWithUcharColors) {
  PointCloud c;
  c.positions.resize(2, 3);
  c.positions << 0.1, 0.2, 0.3, -1, -2, -3;
  c.colors.resize(2, 3);
  c.colors << 255, 0, 127.6, 10, 20, 30;
  Result<std::string> bytes = SerializeNewCloud(c, CloudFormat::kPly);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_NE(bytes->find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(bytes->find("property float x"), std::string::npos);
  EXPECT_NE(bytes->find("property uchar red"), std::string::npos);
  const CloudFile back = ParseOk(*bytes);
  EXPECT_EQ(back.cloud().positions(0, 1), static_cast<double>(0.2f));
  EXPECT_EQ(back.cloud().colors(0, 2), 128);
  EXPECT_EQ(back.cloud().colors(1, 0), 10);
}

TEST(PlyTest, ReadsTheBunnyFixture) {
  Result<CloudFile> file = ReadCloudFile(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->format(), CloudFormat::kPly);
  ASSERT_EQ(file->cloud().size(), 34835);
  EXPECT_FALSE(file->cloud().has_colors());
  const BoundingBox box = ComputeBoundingBox(file->cloud().positions);
  EXPECT_TRUE(box.min.allFinite());
  EXPECT_TRUE(box.max.allFinite());
  EXPECT_GT(box.Diagonal(), 0.0);
  Result<std::string> bytes = ReadFileToString(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(*file->Serialize(file->cloud()), *bytes);
}

}  // namespace
}  // namespace pointmark
