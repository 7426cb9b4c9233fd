#include "server/upload.h"

#include <gtest/gtest.h>

namespace pointmark::server {
namespace {

TEST(UploadBufferTest, AssemblesHeaderThenChunks) {
  UploadBuffer upload(100);
  ASSERT_TRUE(upload.OnHeader(0).ok());
  ASSERT_TRUE(upload.OnChunk("abc").ok());
  ASSERT_TRUE(upload.OnChunk("").ok());
  ASSERT_TRUE(upload.OnChunk("de").ok());
  ASSERT_TRUE(upload.Finish().ok());
  EXPECT_EQ(upload.TakeBytes(), "abcde");
}

TEST(UploadBufferTest, ChunkBeforeHeaderAndSecondHeaderAreInvalid) {
  UploadBuffer upload(100);
  EXPECT_EQ(upload.OnChunk("x").code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(upload.OnHeader(0).ok());
  EXPECT_EQ(upload.OnHeader(0).code(), StatusCode::kInvalidArgument);
}

TEST(UploadBufferTest, MissingHeaderOrDataIsInvalid) {
  UploadBuffer none(100);
  EXPECT_EQ(none.Finish().code(), StatusCode::kInvalidArgument);
  UploadBuffer empty(100);
  ASSERT_TRUE(empty.OnHeader(0).ok());
  EXPECT_EQ(empty.Finish().code(), StatusCode::kInvalidArgument);
}

TEST(UploadBufferTest, DeclaredSizeOverTheLimitIsRefusedBeforeData) {
  UploadBuffer upload(100);
  Status s = upload.OnHeader(101);
  EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
  EXPECT_NE(s.message().find("101"), std::string::npos);
  EXPECT_NE(s.message().find("100"), std::string::npos);
}

TEST(UploadBufferTest, RunningTotalOverTheLimitIsResourceExhausted) {
  UploadBuffer upload(10);
  ASSERT_TRUE(upload.OnHeader(0).ok());
  ASSERT_TRUE(upload.OnChunk(std::string(10, 'a')).ok());
  EXPECT_EQ(upload.OnChunk("b").code(), StatusCode::kResourceExhausted);
}

TEST(UploadBufferTest, DeclaredSizeMustMatch) {
  UploadBuffer longer(100);
  ASSERT_TRUE(longer.OnHeader(3).ok());
  EXPECT_EQ(longer.OnChunk("abcd").code(), StatusCode::kInvalidArgument);
  UploadBuffer shorter(100);
  ASSERT_TRUE(shorter.OnHeader(3).ok());
  ASSERT_TRUE(shorter.OnChunk("ab").ok());
  EXPECT_EQ(shorter.Finish().code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(shorter.OnChunk("c").ok());
  EXPECT_TRUE(shorter.Finish().ok());
}

}  // namespace
}  // namespace pointmark::server
