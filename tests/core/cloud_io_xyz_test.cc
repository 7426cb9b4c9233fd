// XYZ/TXT reading and writing: extra columns as opaque text, comments and
// blank lines kept, exact double round trips.
#include <gtest/gtest.h>

#include <string>

#include "core/io/cloud_io.h"

namespace pointmark {
namespace {

CloudFile ParseOk(const std::string& bytes) {
  Result<CloudFile> r = CloudFile::Parse(bytes, CloudFormat::kXyz);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  if (!r.ok()) std::abort();
  return std::move(r).value();
}

const std::string kText =
    "# scanner export\n"
    "1 2 3 label_a 0.5\n"
    "\n"
    "  -1.5\t2.25e1   3.000 7 8 9\r\n"
    "   # indented comment\n"
    "0.1 0.2 0.30000000000000004\n";

TEST(XyzTest, ReadsCoordinatesAndRoundTripsText) {
  const CloudFile file = ParseOk(kText);
  const PointCloud& c = file.cloud();
  ASSERT_EQ(c.size(), 3);
  EXPECT_EQ(c.positions(1, 0), -1.5);
  EXPECT_EQ(c.positions(1, 1), 22.5);
  EXPECT_EQ(c.positions(2, 2), 0.30000000000000004);
  // Six columns could be colors or normals: extra columns are opaque.
  EXPECT_FALSE(c.has_colors());
  EXPECT_EQ(*file.Serialize(c), kText);
  EXPECT_EQ(file.Describe(), "xyz, 3 points, 3 to 6 columns");
}

TEST(XyzTest, NewPositionsChangeOnlyTheFirstThreeColumns) {
  const CloudFile file = ParseOk(kText);
  PointCloud moved = file.cloud();
  moved.positions(0, 0) = 1.0 / 3.0;
  moved.positions(1, 2) = -1e-310;  // subnormal double
  moved.positions(2, 1) = 0.2;      // unchanged
  // Colors of a replacement are ignored: the file has none.
  moved.colors = Eigen::MatrixX3d::Constant(3, 3, 9);
  Result<std::string> out = file.Serialize(moved);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  const CloudFile back = ParseOk(*out);
  EXPECT_EQ(back.cloud().positions(0, 0), 1.0 / 3.0);
  EXPECT_EQ(back.cloud().positions(1, 2), -1e-310);
  EXPECT_EQ(back.cloud().positions.row(2), file.cloud().positions.row(2));
  EXPECT_NE(out->find("# scanner export\n"), std::string::npos);
  EXPECT_NE(out->find(" 2 3 label_a 0.5\n\n  -1.5\t2.25e1   "), std::string::npos) << *out;
  EXPECT_NE(out->find(" 7 8 9\r\n   # indented comment\n0.1 0.2 0.30000000000000004\n"),
            std::string::npos)
      << *out;
}

TEST(XyzTest, LastLineWithoutNewline) {
  const CloudFile file = ParseOk("1 2 3\n4 5 6");
  EXPECT_EQ(file.cloud().positions(1, 2), 6);
  PointCloud moved = file.cloud();
  moved.positions(1, 2) = 7;
  EXPECT_EQ(*file.Serialize(moved), "1 2 3\n4 5 7");
}

TEST(XyzTest, NewCloudWritesColorsAsExtraColumns) {
  PointCloud c;
  c.positions.resize(2, 3);
  c.positions << 0.1, 0.2, 0.3, 1, 2, 3;
  c.colors.resize(2, 3);
  c.colors << 1, 2, 3, 255.4, 0, 0;
  Result<std::string> bytes = SerializeNewCloud(c, CloudFormat::kXyz);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(*bytes, "0.1 0.2 0.3 1 2 3\n1 2 3 255 0 0\n");
  const CloudFile back = ParseOk(*bytes);
  // Printed at float precision, read back as the shortest decimal.
  EXPECT_EQ(back.cloud().positions(0, 0), 0.1);
}

}  // namespace
}  // namespace pointmark
