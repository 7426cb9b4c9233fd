#include "storage/blob_store.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>

#include "storage/testing/fault_injecting_file_system.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FaultInjectingFileSystem;
using testing::TempDir;
using Op = FaultInjectingFileSystem::Op;

std::string RandomData(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(rng() & 0xff);
  return s;
}

std::unique_ptr<BlobStore> OpenStore(const std::string& root, FileSystem* fs = nullptr) {
  Result<std::unique_ptr<BlobStore>> s = BlobStore::Open({.root = root, .fs = fs});
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return std::move(s).value();
}

// Regular files under `dir`, recursively.
size_t CountFiles(const std::string& dir) {
  size_t n = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) n += e.is_regular_file();
  return n;
}

TEST(BlobStoreTest, StreamedPutAndGetRoundTrip) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  const std::string data = RandomData(1 << 20, 1);
  auto w = *store->NewWriter();
  for (size_t off = 0; off < data.size(); off += 70001)
    PM_ASSERT_OK(w->Append(data.substr(off, 70001)));
  Result<std::string> hash = w->Commit();
  ASSERT_TRUE(hash.ok()) << hash.status().ToString();
  EXPECT_EQ(*hash, Sha256Hex(data));  // content-addressed
  EXPECT_EQ(w->Append("more").code(), StatusCode::kFailedPrecondition);

  const std::string path = store->PathFor(*hash);
  EXPECT_EQ(path, dir.path() + "/" + hash->substr(0, 2) + "/" + hash->substr(2));
  EXPECT_EQ(testing::ReadAll(path), data);
  EXPECT_EQ(*store->Get(*hash), data);
  EXPECT_TRUE(*store->Exists(*hash));
  PM_EXPECT_OK(store->Verify(*hash));

  auto r = *store->NewReader(*hash);
  EXPECT_EQ(r->size(), data.size());
  std::string streamed;
  char buf[4096];
  while (true) {
    Result<size_t> n = r->Read(buf, sizeof buf);
    ASSERT_TRUE(n.ok());
    if (*n == 0) break;
    streamed.append(buf, *n);
  }
  EXPECT_EQ(streamed, data);
  // No temp file is left behind.
  EXPECT_EQ(CountFiles(dir.Sub("tmp")), 0u);
}

TEST(BlobStoreTest, EmptyAndDuplicateBlobs) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  EXPECT_EQ(*store->Put(""), Sha256Hex(""));
  EXPECT_EQ(*store->Get(Sha256Hex("")), "");
  EXPECT_EQ(*store->Put("same"), *store->Put("same"));
  EXPECT_EQ(*store->Get(Sha256Hex("same")), "same");
  EXPECT_EQ(CountFiles(dir.path()), 2u);
}

TEST(BlobStoreTest, MissingAndMalformedHashes) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  EXPECT_EQ(store->Get(Sha256Hex("absent")).status().code(), StatusCode::kNotFound);
  EXPECT_FALSE(*store->Exists(Sha256Hex("absent")));
  EXPECT_EQ(store->Get("../../etc/passwd").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(store->Get(std::string(64, 'A')).status().code(), StatusCode::kInvalidArgument);
}

TEST(BlobStoreTest, CorruptBlobIsDataLoss) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  const std::string data = RandomData(100000, 2);
  const std::string hash = *store->Put(data);
  std::string bytes = data;
  bytes[54321] ^= 0x10;
  testing::WriteAll(store->PathFor(hash), bytes);
  EXPECT_EQ(store->Get(hash).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(store->Verify(hash).code(), StatusCode::kDataLoss);
  // A truncated file too.
  testing::WriteAll(store->PathFor(hash), data.substr(0, 10));
  EXPECT_EQ(store->Get(hash).status().code(), StatusCode::kDataLoss);
}

// Each durability step failing leaves no blob under its name and no temp file.
TEST(BlobStoreTest, FailedWriteStepsLeaveNoBlob) {
  for (Op op : {Op::kAppend, Op::kSync, Op::kClose, Op::kRename, Op::kSyncDir}) {
    SCOPED_TRACE(static_cast<int>(op));
    TempDir dir;
    FaultInjectingFileSystem fs;
    auto store = OpenStore(dir.path(), &fs);
    const std::string data = RandomData(5000, 3);
    fs.FailOn(op);
    Result<std::string> hash = store->Put(data);
    EXPECT_FALSE(hash.ok());
    fs.DisarmAll();
    EXPECT_FALSE(*store->Exists(Sha256Hex(data)));
    EXPECT_EQ(CountFiles(dir.path()), 0u);
    // The store still works afterwards.
    EXPECT_EQ(*store->Put(data), Sha256Hex(data));
  }
}

// Issue 14, finding 3: when the directory fsync failed after the rename, Put
// deleted the final file, even when that content-addressed blob already existed
// and another asset referenced it.
TEST(BlobStoreTest, RegressionFailedDirectoryFsyncKeepsABlobThatAlreadyExisted) {
  TempDir dir;
  FaultInjectingFileSystem fs;
  auto store = OpenStore(dir.path(), &fs);
  const std::string data = RandomData(5000, 4);
  const std::string hash = *store->Put(data);
  fs.FailOn(Op::kSyncDir);
  EXPECT_FALSE(store->Put(data).ok());
  fs.DisarmAll();
  Result<std::string> back = store->Get(hash);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, data);
}

TEST(BlobStoreTest, AbandonedWriterRemovesItsTempFile) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  {
    auto w = *store->NewWriter();
    PM_ASSERT_OK(w->Append("partial"));
    EXPECT_EQ(CountFiles(dir.Sub("tmp")), 1u);
  }
  EXPECT_EQ(CountFiles(dir.path()), 0u);
}

TEST(BlobStoreTest, GcRemovesOnlyUnreferencedOldBlobs) {
  TempDir dir;
  auto store = OpenStore(dir.path());
  const std::string kept = *store->Put("referenced");
  const std::string old_orphan = *store->Put("orphan, old");
  const std::string young_orphan = *store->Put("orphan, young");
  // A stale temp file of a crashed write.
  testing::WriteAll(dir.Sub("tmp/deadbeef.tmp"), "junk");

  const int64_t hour = int64_t{3600} * 1000000;
  auto mtime = [&](const std::string& path) {
    Result<FileInfo> info = FileSystem::Default()->Stat(path);
    EXPECT_TRUE(info.ok());
    return info->mtime_us;
  };
  // Age everything by 2 hours except the young orphan: set "now" 2 h after its
  // siblings' mtime and keep the young one fresh by rewriting it "then".
  const int64_t now = mtime(store->PathFor(old_orphan)) + 2 * hour;
  std::filesystem::last_write_time(
      store->PathFor(young_orphan),
      std::filesystem::last_write_time(store->PathFor(young_orphan)) + std::chrono::hours(2));

  std::unordered_set<std::string> referenced = {kept};
  Result<GcReport> report = store->CollectGarbage(referenced, now, hour);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->removed, std::vector<std::string>{old_orphan});
  EXPECT_EQ(report->removed_bytes, std::string("orphan, old").size());
  EXPECT_EQ(report->removed_temp_files, 1u);
  EXPECT_EQ(report->kept_referenced, 1u);
  EXPECT_EQ(report->kept_young, 1u);
  EXPECT_FALSE(*store->Exists(old_orphan));
  EXPECT_TRUE(*store->Exists(kept));
  EXPECT_TRUE(*store->Exists(young_orphan));

  // A second pass with nothing referenced and a huge "now" removes the rest.
  report = store->CollectGarbage({}, now + 100 * hour, hour);
  ASSERT_TRUE(report.ok());
  EXPECT_EQ(report->removed.size(), 2u);
  EXPECT_EQ(CountFiles(dir.path()), 0u);
  EXPECT_EQ(store->CollectGarbage({}, now, -1).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::storage
