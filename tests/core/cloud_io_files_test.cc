// Format detection, names, whole-file helpers and CloudFile value semantics.
#include <gtest/gtest.h>

#include <string>

#include "core/io/cloud_io.h"

namespace pointmark {
namespace {

TEST(CloudFilesTest, DetectsByExtensionThenContent) {
  EXPECT_EQ(DetectCloudFormat("scan.PLY", ""), CloudFormat::kPly);
  EXPECT_EQ(DetectCloudFormat("a/b.pcd", "ply\n"), CloudFormat::kPcd);
  EXPECT_EQ(DetectCloudFormat("points.xyz", "ply\n"), CloudFormat::kXyz);
  EXPECT_EQ(DetectCloudFormat("points.Txt", ""), CloudFormat::kXyz);
  EXPECT_EQ(DetectCloudFormat("upload", "ply\r\nformat ascii 1.0"), CloudFormat::kPly);
  EXPECT_EQ(DetectCloudFormat("upload", "# .PCD v0.7"), CloudFormat::kPcd);
  EXPECT_EQ(DetectCloudFormat("upload.bin", "VERSION 0.7\n"), CloudFormat::kPcd);
  EXPECT_EQ(DetectCloudFormat("upload", "1 2 3\n"), CloudFormat::kXyz);
  EXPECT_EQ(DetectCloudFormat("", "plyx"), CloudFormat::kXyz);
  EXPECT_EQ(CloudFormatName(CloudFormat::kPly), "ply");
  EXPECT_EQ(CloudFormatName(CloudFormat::kXyz), "xyz");
  EXPECT_EQ(CloudFormatName(CloudFormat::kPcd), "pcd");
}

TEST(CloudFilesTest, WriteReadAndReadCloudFile) {
  PointCloud c;
  c.positions.resize(2, 3);
  c.positions << 1, 2, 3, 4, 5, 6;
  for (CloudFormat format : {CloudFormat::kPly, CloudFormat::kPcd, CloudFormat::kXyz}) {
    Result<std::string> bytes = SerializeNewCloud(c, format);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    // No extension: the format must come from the content.
    const std::string path =
        testing::TempDir() + "/cloud_io_files_" + std::string(CloudFormatName(format));
    ASSERT_TRUE(WriteStringToFile(path, *bytes).ok());
    EXPECT_EQ(*ReadFileToString(path), *bytes);
    Result<CloudFile> file = ReadCloudFile(path);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    EXPECT_EQ(file->format(), format);
    EXPECT_EQ(file->cloud().positions, c.positions);
  }
}

TEST(CloudFilesTest, FileBufferHoldsTheFileExactly) {
  std::string bytes(3 << 20, '\0');  // spans more than one huge page
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>((i * 2654435761u) >> 13);
  const std::string path = testing::TempDir() + "/cloud_io_file_buffer";
  ASSERT_TRUE(WriteStringToFile(path, bytes).ok());
  Result<FileBuffer> buffer = FileBuffer::Read(path);
  ASSERT_TRUE(buffer.ok()) << buffer.status().ToString();
  EXPECT_TRUE(buffer->bytes() == bytes);
  FileBuffer moved = std::move(*buffer);
  EXPECT_TRUE(moved.bytes() == bytes);
  ASSERT_TRUE(WriteStringToFile(path, "").ok());
  Result<FileBuffer> empty = FileBuffer::Read(path);
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->bytes().empty());
  EXPECT_EQ(FileBuffer::Read(testing::TempDir() + "/no_such_file").status().code(),
            StatusCode::kNotFound);
}

TEST(CloudFilesTest, MissingFilesAndBadPaths) {
  Result<std::string> missing = ReadFileToString(testing::TempDir() + "/no_such_cloud.ply");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(ReadCloudFile(testing::TempDir() + "/no_such_cloud.ply").status().code(),
            StatusCode::kNotFound);
  EXPECT_FALSE(WriteStringToFile(testing::TempDir() + "/no_such_dir/x.ply", "x").ok());
  // Parse errors name the file.
  const std::string path = testing::TempDir() + "/cloud_io_bad.xyz";
  ASSERT_TRUE(WriteStringToFile(path, "1 2\n").ok());
  const Status s = ReadCloudFile(path).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find(path + ": xyz: line 1"), std::string::npos) << s.message();
}

TEST(CloudFilesTest, SerializeChecksTheReplacement) {
  Result<CloudFile> file = CloudFile::Parse("1 2 3\n4 5 6\n", CloudFormat::kXyz);
  ASSERT_TRUE(file.ok());
  PointCloud wrong;
  wrong.positions = Eigen::MatrixX3d::Zero(3, 3);
  EXPECT_EQ(file->Serialize(wrong).status().code(), StatusCode::kInvalidArgument);
  PointCloud nan = file->cloud();
  nan.positions(1, 1) = std::nan("");
  Result<std::string> out = file->Serialize(nan);
  ASSERT_FALSE(out.ok());
  EXPECT_NE(out.status().message().find("point 1"), std::string::npos);
  PointCloud empty;
  EXPECT_EQ(SerializeNewCloud(empty, CloudFormat::kPly).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(CloudFilesTest, CopiesAreIndependentValues) {
  Result<CloudFile> file = CloudFile::Parse("1 2 3\n", CloudFormat::kXyz);
  ASSERT_TRUE(file.ok());
  CloudFile copy = *file;
  CloudFile moved = std::move(copy);
  copy = moved;
  EXPECT_EQ(copy.cloud().positions, file->cloud().positions);
  EXPECT_EQ(moved.Describe(), file->Describe());
  EXPECT_EQ(copy.format(), CloudFormat::kXyz);
}

TEST(CloudFormatTest, ParseIsTheInverseOfName) {
  for (CloudFormat f : {CloudFormat::kPly, CloudFormat::kXyz, CloudFormat::kPcd}) {
    EXPECT_EQ(*ParseCloudFormat(CloudFormatName(f)), f);
  }
  EXPECT_EQ(*ParseCloudFormat("txt"), CloudFormat::kXyz);
  Result<CloudFormat> bad = ParseCloudFormat("obj");
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("'obj'"), std::string::npos) << bad.status().ToString();
}

TEST(CloudFormatTest, ResolveUsesTheNameElseDetection) {
  EXPECT_EQ(*ResolveCloudFormat("pcd", "a.ply", "ply\n"), CloudFormat::kPcd);
  EXPECT_EQ(*ResolveCloudFormat("", "a.pcd", ""), CloudFormat::kPcd);
  EXPECT_EQ(*ResolveCloudFormat("", "noext", "ply\nformat ascii 1.0\n"), CloudFormat::kPly);
  EXPECT_EQ(ResolveCloudFormat("obj", "", "").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark
