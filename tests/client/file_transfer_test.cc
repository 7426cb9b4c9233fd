#include "client/file_transfer.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

namespace pointmark::client {
namespace {

namespace fs = std::filesystem;

class FileTransferTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/pointmark_file_transfer_XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }

  size_t EntriesInDir() const {
    return static_cast<size_t>(std::distance(fs::directory_iterator(dir_), {}));
  }

  std::string dir_;
};

TEST_F(FileTransferTest, ReaderReturnsTheFileInBoundedChunks) {
  // 2.5 chunks of random bytes: the pieces must concatenate to the original.
  std::mt19937 rng(7);
  std::string original(kChunkBytes * 5 / 2, '\0');
  for (char& c : original) c = static_cast<char>(rng());
  const std::string path = dir_ + "/in.bin";
  std::ofstream(path, std::ios::binary) << original;

  std::unique_ptr<ChunkedFileReader> reader;
  ASSERT_FALSE(ChunkedFileReader::Open(path, &reader).has_value());
  EXPECT_EQ(reader->size(), original.size());
  std::string joined, chunk, error;
  int chunks = 0;
  while (reader->Next(&chunk, &error)) {
    EXPECT_LE(chunk.size(), kChunkBytes);
    joined += chunk;
    ++chunks;
  }
  EXPECT_TRUE(error.empty()) << error;
  EXPECT_EQ(chunks, 3);
  EXPECT_EQ(joined, original);
  EXPECT_EQ(reader->bytes_read(), original.size());
}

TEST_F(FileTransferTest, ReaderReportsMissingFileWithItsPath) {
  std::unique_ptr<ChunkedFileReader> reader;
  auto err = ChunkedFileReader::Open(dir_ + "/absent.ply", &reader);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("absent.ply"), std::string::npos);
}

TEST_F(FileTransferTest, OutputWithoutCommitLeavesNothingAndKeepsTheOldFile) {
  const std::string path = dir_ + "/out.ply";
  std::ofstream(path) << "old";
  {
    std::unique_ptr<AtomicOutputFile> out;
    ASSERT_FALSE(AtomicOutputFile::Open(path, &out).has_value());
    ASSERT_FALSE(out->Append("partial new content").has_value());
    EXPECT_EQ(EntriesInDir(), 2u);  // the old file and the temporary one
  }
  EXPECT_EQ(EntriesInDir(), 1u);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "old");
}

TEST_F(FileTransferTest, CommitReplacesTheDestinationAndDigestMatchesKnownVector) {
  const std::string path = dir_ + "/out.ply";
  std::unique_ptr<AtomicOutputFile> out;
  ASSERT_FALSE(AtomicOutputFile::Open(path, &out).has_value());
  ASSERT_FALSE(out->Append("a").has_value());
  ASSERT_FALSE(out->Append("bc").has_value());
  // FIPS 180-2 test vector for "abc".
  EXPECT_EQ(out->Sha256Hex(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  ASSERT_FALSE(out->Commit().has_value());
  out.reset();
  EXPECT_EQ(EntriesInDir(), 1u);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "abc");
}

TEST_F(FileTransferTest, OutputIntoMissingDirectoryFails) {
  std::unique_ptr<AtomicOutputFile> out;
  auto err = AtomicOutputFile::Open(dir_ + "/no/such/dir/out.ply", &out);
  ASSERT_TRUE(err.has_value());
  EXPECT_NE(err->find("no/such/dir"), std::string::npos);
}

}  // namespace
}  // namespace pointmark::client
