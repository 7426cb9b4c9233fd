// Malformed input: one test per class of defect, each checking the status code
// and that the message names the place (line or byte offset); then mutated and
// truncated files, which must fail cleanly (run under ASan/UBSan).
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "core/io/cloud_io.h"

namespace pointmark {
namespace {

template <typename T>
void Put(std::string* s, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s->append(b, sizeof(T));
}

const std::string kPlyFloatHeader =
    "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nend_header\n";

std::string PlyWithValues(const float (&v)[9]) {
  std::string s = kPlyFloatHeader;
  for (float f : v) Put(&s, f);
  return s;
}

Status ParseStatus(const std::string& bytes, CloudFormat format,
                   const CloudReadOptions& options = {}) {
  return CloudFile::Parse(bytes, format, options).status();
}

void ExpectError(const Status& s, StatusCode code, const std::string& place,
                 const std::string& what = "") {
  EXPECT_EQ(s.code(), code) << s.ToString();
  EXPECT_NE(s.message().find(place), std::string::npos)
      << "no '" << place << "' in: " << s.message();
  if (!what.empty()) {
    EXPECT_NE(s.message().find(what), std::string::npos) << s.message();
  }
}

TEST(MalformedTest, TruncatedBinary) {
  std::string bytes = PlyWithValues({1, 2, 3, 4, 5, 6, 7, 8, 9});
  bytes.resize(bytes.size() - 2);
  ExpectError(ParseStatus(bytes, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(kPlyFloatHeader.size()), "34 bytes remain");

  // Inside a variable-size record the exact property is named.
  std::string faces =
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nelement face 2\n"
      "property list uchar int vertex_indices\nproperty uchar flag\nend_header\n";
  for (float f : {1.f, 2.f, 3.f}) Put(&faces, f);
  Put<uint8_t>(&faces, 1);
  Put<int32_t>(&faces, 0);
  Put<uint8_t>(&faces, 0);  // face 0 ends here; face 1 has its count but no flag
  const size_t flag_at = faces.size() + 1;
  Put<uint8_t>(&faces, 0);
  ExpectError(ParseStatus(faces, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(flag_at), "face 1 (property 'flag'");

  std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA binary\n";
  const size_t data = pcd.size();
  pcd.append(20, '\0');
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(data), "20 bytes");
}

TEST(MalformedTest, HugeDeclaredCountFailsBeforeAllocating) {
  // Under ASan an attempt to allocate ~100 GB would abort the test.
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty double x\n"
      "property double y\nproperty double z\nend_header\n";
  ply.append(1024, '\0');
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kInvalidArgument, "byte offset",
              "4000000000 records");

  std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  ascii.append(1024, '1');
  ExpectError(ParseStatus(ascii, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 8",
              "4000000000 records");

  std::string faces =
      "ply\nformat binary_little_endian 1.0\nelement face 18446744073709551615\n"
      "property list uint int vertex_indices\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  faces.append(1024, '\0');
  ExpectError(ParseStatus(faces, CloudFormat::kPly), StatusCode::kInvalidArgument, "byte offset",
              "element 'face'");

  std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4000000000\nHEIGHT 1000\n"
      "DATA binary\n";
  pcd.append(1024, '\0');
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument, "byte offset");

  std::string compressed =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 300000000\n"
      "POINTS 300000000\nDATA binary_compressed\n";
  Put<uint32_t>(&compressed, 16);
  Put<uint32_t>(&compressed, 3600000000u);
  compressed.append(16, '\0');
  ExpectError(ParseStatus(compressed, CloudFormat::kPcd), StatusCode::kInvalidArgument,
              "byte offset", "cannot decode to 3600000000 bytes");
}

// Issue 14, finding 1: a 49 MB binary_compressed PCD of 4,095 points, each with
// a 1 MiB padding field, decompressed to 4.3 GB before the cloud was refused.
// Both shapes of that bomb must be refused from the header and sizes alone.
std::string CompressedPcd(const std::string& fields, const std::string& sizes,
                          const std::string& counts, uint64_t points, uint32_t compressed,
                          uint32_t uncompressed) {
  std::string pcd = "VERSION 0.7\nFIELDS " + fields + "\nSIZE " + sizes + "\nTYPE" +
                    std::string(sizes.size() / 2 + 1, ' ') + "\nCOUNT " + counts + "\nWIDTH " +
                    std::to_string(points) + "\nPOINTS " + std::to_string(points) +
                    "\nDATA binary_compressed\n";
  Put<uint32_t>(&pcd, compressed);
  Put<uint32_t>(&pcd, uncompressed);
  pcd.append(compressed, '\0');
  return pcd;
}

TEST(MalformedTest, RegressionDecompressionBombIsRefusedFromTheSizes) {
  // TYPE is filled in by hand: every field is a float.
  auto with_types = [](std::string pcd, int fields) {
    std::string types = "TYPE";
    for (int f = 0; f < fields; ++f) types += " F";
    const size_t at = pcd.find("TYPE");
    return pcd.replace(at, pcd.find('\n', at) - at, types);
  };
  // A point of 1 MiB + 12 bytes: refused by the bytes per point, whatever the data.
  const uint32_t stride = 12 + (1u << 20);
  const std::string wide = with_types(CompressedPcd("x y z _", "4 4 4 4", "1 1 1 262144", 4095,
                                                    4095u * stride / 80, 4095u * stride),
                                      4);
  ExpectError(ParseStatus(wide, CloudFormat::kPcd), StatusCode::kResourceExhausted, "line 2",
              "a point takes 1048588 bytes, more than the limit of 1024");

  // Narrow points, but 80x expansion: refused by the expansion ratio.
  const uint32_t points = 2'000'000;
  const std::string deep = with_types(
      CompressedPcd("x y z", "4 4 4", "1 1 1", points, points * 12 / 80, points * 12), 3);
  ExpectError(ParseStatus(deep, CloudFormat::kPcd), StatusCode::kResourceExhausted, "byte offset",
              "more than 16 times the file's");

  // The limits are options: lifted, the same bytes reach the LZF decoder, which
  // refuses the zero-filled stream.
  CloudReadOptions lifted;
  lifted.max_expansion = 100;
  EXPECT_EQ(ParseStatus(deep, CloudFormat::kPcd, lifted).code(), StatusCode::kInvalidArgument);
}

TEST(MalformedTest, PlyVertexWiderThanTheLimitIsRefused) {
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex 2\n";
  for (int k = 0; k < 200; ++k) ply += "property double p" + std::to_string(k) + "\n";
  ply += "property float x\nproperty float y\nproperty float z\nend_header\n";
  ply.append(2 * (200 * 8 + 12), '\0');
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kResourceExhausted, "line 3",
              "a vertex takes at least 1612 bytes");
  CloudReadOptions wide;
  wide.max_point_bytes = 2048;
  EXPECT_TRUE(ParseStatus(ply, CloudFormat::kPly, wide).ok());
}

TEST(MalformedTest, UnknownType) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float128 y\n"
      "property float z\nend_header\n1 2 3\n";
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 5",
              "unknown PLY type 'float128'");
  const std::string list =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty list float int idx\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n";
  ExpectError(ParseStatus(list, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 4",
              "not an integer type");
  const std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n";
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument, "line 4",
              "unsupported TYPE 'F' with SIZE '2'");
}

TEST(MalformedTest, NanCoordinateNamesTheVertex) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  ExpectError(ParseStatus(PlyWithValues({1, 2, 3, 4, 5, 6, 7, nan, 9}), CloudFormat::kPly),
              StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(kPlyFloatHeader.size() + 28),
              "vertex 2 has a non-finite coordinate (y = nan)");
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n1 2 3\nnan 5 6\n";
  ExpectError(ParseStatus(ascii, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 9",
              "vertex 1");
  ExpectError(ParseStatus("1 2 3\n\n4 5 nan\n", CloudFormat::kXyz), StatusCode::kInvalidArgument,
              "line 3", "point 1");
  std::string pcd = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA binary\n";
  const size_t data = pcd.size();
  for (float f : {1.f, 2.f, 3.f, nan, 5.f, 6.f}) Put(&pcd, f);
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(data + 12), "point 1");
}

TEST(MalformedTest, InfCoordinate) {
  const float inf = std::numeric_limits<float>::infinity();
  ExpectError(ParseStatus(PlyWithValues({1, 2, 3, 4, 5, -inf, 7, 8, 9}), CloudFormat::kPly),
              StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(kPlyFloatHeader.size() + 20),
              "vertex 1 has a non-finite coordinate (z = -inf)");
  const std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\ninf 0 0\n";
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument, "line 7",
              "point 0");
  // Out of double range is not a number at all.
  ExpectError(ParseStatus("1 2 1e999\n", CloudFormat::kXyz), StatusCode::kInvalidArgument,
              "line 1");
}

// Issue 14, finding 8: a NaN or infinite float color passed the parse and was
// refused only after the whole Embed had run.
TEST(MalformedTest, RegressionNonFiniteColorIsRefusedAtParse) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nproperty float red\nproperty float green\n"
      "property float blue\n";
  std::string fixed = header + "end_header\n";
  for (float f : {0.f, 0.f, 0.f, 0.5f, 0.5f, 0.5f, 1.f, 1.f, 1.f, 0.5f, nan, 0.5f}) Put(&fixed, f);
  ExpectError(ParseStatus(fixed, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(header.size() + 11 + 24 + 16),
              "vertex 1 has a non-finite color (green = nan)");

  // A list property makes the records variable-size: the other reading path.
  std::string variable = header + "property list uchar int n\nend_header\n";
  for (float f : {0.f, 0.f, 0.f, 0.5f}) Put(&variable, f);
  Put(&variable, std::numeric_limits<float>::infinity());
  Put(&variable, 0.5f);
  Put<uint8_t>(&variable, 0);
  for (float f : {1.f, 1.f, 1.f, 0.5f, 0.5f, 0.5f}) Put(&variable, f);
  Put<uint8_t>(&variable, 0);
  ExpectError(ParseStatus(variable, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(header.size() + 37 + 16),
              "vertex 0 has a non-finite color (green = inf)");

  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nproperty float red\n"
      "property float green\nproperty float blue\nend_header\n"
      "0 0 0 1 1 1\n1 1 1 nan 1 1\n";
  ExpectError(ParseStatus(ascii, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 12",
              "vertex 1 has a non-finite color (red = nan)");
}

TEST(MalformedTest, EmptyCloud) {
  const std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 3", "empty");
  ExpectError(ParseStatus("# only a comment\n\n", CloudFormat::kXyz), StatusCode::kInvalidArgument,
              "line 2", "empty");
  ExpectError(ParseStatus("", CloudFormat::kXyz), StatusCode::kInvalidArgument, "line 1", "empty");
  const std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 0\nPOINTS 0\nDATA binary\n";
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument, "line 6", "empty");
}

TEST(MalformedTest, MissingX) {
  const std::string ply =
      "ply\nformat ascii 1.0\ncomment no x\nelement vertex 1\nproperty float y\n"
      "property float z\nend_header\n2 3\n";
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 4", "'x'");
  const std::string list_x =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\n"
      "property float y\nproperty float z\nend_header\n1 1 2 3\n";
  ExpectError(ParseStatus(list_x, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 3",
              "'x'");
  const std::string pcd =
      "VERSION 0.7\nFIELDS a y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n";
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument, "line 2", "'x'");
  ExpectError(ParseStatus("1 2 3\n4 5\n", CloudFormat::kXyz), StatusCode::kInvalidArgument,
              "line 2", "at least 3 columns");
}

TEST(MalformedTest, BadListCount) {
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uint int vertex_indices\nend_header\n";
  for (float f : {1.f, 2.f, 3.f}) Put(&ply, f);
  const size_t count_at = ply.size();
  Put<uint32_t>(&ply, 1000000);
  for (int i = 0; i < 3; ++i) Put<int32_t>(&ply, i);
  ExpectError(ParseStatus(ply, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(count_at), "declares 1000000 items");

  std::string negative =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty list char float w\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n";
  const size_t neg_at = negative.size();
  negative += static_cast<char>(-2);
  negative.append(12, '\0');
  ExpectError(ParseStatus(negative, CloudFormat::kPly), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(neg_at), "negative list count -2");

  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
      "end_header\n1 2 3\n4 0 1 2\n";
  ExpectError(ParseStatus(ascii, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 11",
              "data ends inside face 0");
  const std::string ascii_huge =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uint int vertex_indices\nend_header\n1 2 3\n4000000000 1\n";
  ExpectError(ParseStatus(ascii_huge, CloudFormat::kPly), StatusCode::kInvalidArgument, "line 11",
              "'4000000000' items");
}

TEST(MalformedTest, BadPcdHeader) {
  struct Case {
    std::string header;
    std::string place;
    std::string what;
  };
  const std::string tail = "WIDTH 1\nDATA ascii\n1 2 3\n";
  const Case cases[] = {
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\n" + tail, "line 3", "SIZE has 2 entries"},
      {"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOLOUR 1\n" + tail, "line 5",
       "'COLOUR'"},
      {"VERSION 0.5\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n" + tail, "line 1", "VERSION"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\n", "line 4", "no DATA line"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 0 1\n" + tail, "line 4", "COUNT '0'"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n", "line 6",
       "POINTS 3 differs"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nVIEWPOINT 0 0 0\n" + tail, "line 4", "VIEWPOINT"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nDATA binary_lzma\n", "line 4", "DATA must be"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nWIDTH 1\nDATA ascii\n1 2 3\n", "line 5",
       "second WIDTH"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n10 20 30\n1 2\n", "line 7",
       "expected 3 values"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n4 5 6\n", "line 7",
       "more point lines"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.header);
    ExpectError(ParseStatus(c.header, CloudFormat::kPcd), StatusCode::kInvalidArgument, c.place,
                c.what);
  }
}

TEST(MalformedTest, BadPlyHeader) {
  ExpectError(ParseStatus("plx\nformat ascii 1.0\n", CloudFormat::kPly),
              StatusCode::kInvalidArgument, "line 1");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 4", "no 'end_header'");
  ExpectError(ParseStatus("ply\nformat ascii 2.0\nend_header\n", CloudFormat::kPly),
              StatusCode::kInvalidArgument, "line 2", "version");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex -1\nend_header\n", CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 3");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\n"
                  "end_header\n",
                  CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 5", "second property 'x'");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                  "property float z\nend_header\n1 2 zz\n",
                  CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 8", "'zz' is not a float");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty float y\n"
                  "property float z\nend_header\n256 2 3\n",
                  CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 8", "'256' is not a uchar");
  ExpectError(
      ParseStatus("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                  "property float z\nend_header\n1 2 3\n\n4\n",
                  CloudFormat::kPly),
      StatusCode::kInvalidArgument, "line 10", "after the last element");
}

TEST(MalformedTest, CorruptLzfData) {
  std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary_compressed\n";
  const size_t at = pcd.size();
  Put<uint32_t>(&pcd, 3);
  Put<uint32_t>(&pcd, 12);
  // A back-reference before the start of the output.
  pcd += std::string("\x20\x05\x00", 3);
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(at + 8), "LZF");

  std::string lying =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary_compressed\n";
  Put<uint32_t>(&lying, 100);
  Put<uint32_t>(&lying, 12);
  lying.append(13, '\0');
  ExpectError(ParseStatus(lying, CloudFormat::kPcd), StatusCode::kInvalidArgument,
              "byte offset " + std::to_string(at), "compressed size 100 exceeds the 13 bytes");
}

TEST(MalformedTest, TooManyPoints) {
  CloudReadOptions options;
  options.max_points = 2;
  ExpectError(ParseStatus(PlyWithValues({1, 2, 3, 4, 5, 6, 7, 8, 9}), CloudFormat::kPly, options),
              StatusCode::kResourceExhausted, "byte offset", "limit of 2");
  ExpectError(ParseStatus("1 2 3\n4 5 6\n# c\n7 8 9\n", CloudFormat::kXyz, options),
              StatusCode::kResourceExhausted, "line 4", "limit of 2");
  const std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nPOINTS 3\n"
      "DATA ascii\n1 2 3\n4 5 6\n7 8 9\n";
  ExpectError(ParseStatus(pcd, CloudFormat::kPcd, options), StatusCode::kResourceExhausted,
              "line 6", "limit of 2");
  options.max_points = 3;
  EXPECT_TRUE(ParseStatus(pcd, CloudFormat::kPcd, options).ok());
}

// Valid small files of every kind, to mutate below.
std::vector<std::pair<std::string, CloudFormat>> Seeds() {
  std::vector<std::pair<std::string, CloudFormat>> seeds;
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
      "property list uchar ushort n\nproperty float y\nproperty float z\nproperty uchar red\n"
      "property uchar green\nproperty uchar blue\nelement face 2\n"
      "property list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 4; ++i) {
    Put<float>(&ply, i * 0.5f);
    Put<uint8_t>(&ply, static_cast<uint8_t>(i % 3));
    for (int k = 0; k < i % 3; ++k) Put<uint16_t>(&ply, static_cast<uint16_t>(k));
    Put<float>(&ply, 1.0f);
    Put<float>(&ply, -1.0f);
    ply.append("\x01\x02\x03", 3);
  }
  for (int f = 0; f < 2; ++f) {
    Put<uint8_t>(&ply, 3);
    for (int v = 0; v < 3; ++v) Put<int32_t>(&ply, v);
  }
  seeds.emplace_back(ply, CloudFormat::kPly);
  seeds.emplace_back(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nproperty list uchar int idx\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n1 2 3 2 4 5\n4 5 6 0\n3 0 1 1\n",
      CloudFormat::kPly);
  seeds.emplace_back(
      "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\n"
      "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3 4.2e-39\n4 5 6 0\n",
      CloudFormat::kPcd);
  std::string pcd =
      "VERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 2\nTYPE F F F U\nCOUNT 1 1 1 2\n"
      "WIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA binary_compressed\n";
  std::string columns;
  for (int i = 0; i < 3 * 3; ++i) Put<float>(&columns, static_cast<float>(i));
  for (int i = 0; i < 3 * 2; ++i) Put<uint16_t>(&columns, static_cast<uint16_t>(i));
  Put<uint32_t>(&pcd, static_cast<uint32_t>(columns.size() + 2));
  Put<uint32_t>(&pcd, static_cast<uint32_t>(columns.size()));
  pcd += static_cast<char>(31);
  pcd.append(columns, 0, 32);
  pcd += static_cast<char>(columns.size() - 33);
  pcd.append(columns, 32, std::string::npos);
  seeds.emplace_back(pcd, CloudFormat::kPcd);
  seeds.emplace_back("# c\n1 2 3 a b\n4 5 6\n", CloudFormat::kXyz);
  return seeds;
}

TEST(MalformedTest, SeedsAreValid) {
  for (const auto& [bytes, format] : Seeds()) {
    Result<CloudFile> file = CloudFile::Parse(bytes, format);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    EXPECT_EQ(*file->Serialize(file->cloud()), bytes);
  }
}

TEST(MalformedTest, EveryTruncationFailsCleanly) {
  for (const auto& [bytes, format] : Seeds()) {
    const int64_t whole = CloudFile::Parse(bytes, format)->cloud().size();
    const size_t keep = bytes.back() == '\n' ? bytes.size() - 1 : bytes.size();
    int refused = 0;
    for (size_t n = 0; n < keep; ++n) {
      Result<CloudFile> cut = CloudFile::Parse(bytes.substr(0, n), format);
      const std::string where = std::string(CloudFormatName(format)) + " seed cut to " +
                                std::to_string(n) + " of " + std::to_string(bytes.size());
      if (!cut.ok()) {
        EXPECT_EQ(cut.status().code(), StatusCode::kInvalidArgument) << where;
        ++refused;
      } else {
        // Only XYZ, which declares no count, may read a cut as fewer points.
        EXPECT_EQ(format, CloudFormat::kXyz) << where << " parsed";
        EXPECT_LT(cut->cloud().size(), whole) << where;
      }
    }
    EXPECT_GT(refused, 0) << CloudFormatName(format);
  }
}

TEST(MalformedTest, RandomMutationsNeverCrash) {
  std::mt19937 rng(2024);
  int failures = 0;
  for (const auto& [bytes, format] : Seeds()) {
    for (int trial = 0; trial < 2000; ++trial) {
      std::string m = bytes;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const size_t at = rng() % m.size();
        switch (rng() % 3) {
          case 0:
            m[at] = static_cast<char>(rng());
            break;
          case 1:
            m.erase(at, 1 + rng() % 3);
            break;
          default:
            m.insert(at, 1, static_cast<char>(rng()));
            break;
        }
        if (m.empty()) m = "x";
      }
      Result<CloudFile> file = CloudFile::Parse(m, format);
      if (!file.ok()) {
        ++failures;
        EXPECT_TRUE(file.status().code() == StatusCode::kInvalidArgument ||
                    file.status().code() == StatusCode::kResourceExhausted)
            << file.status().ToString();
        EXPECT_FALSE(file.status().message().empty());
        continue;
      }
      // Whatever parsed must write back and parse again to the same cloud.
      Result<std::string> out = file->Serialize(file->cloud());
      ASSERT_TRUE(out.ok()) << out.status().ToString();
      Result<CloudFile> again = CloudFile::Parse(*out, format);
      ASSERT_TRUE(again.ok()) << again.status().ToString();
      EXPECT_EQ(again->cloud().positions, file->cloud().positions);
    }
  }
  EXPECT_GT(failures, 0);
}

}  // namespace
}  // namespace pointmark
