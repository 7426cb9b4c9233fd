// BasisCache on a real escrow: an asset embedded by EmbedService, then its
// cache blobs served, deleted, damaged or contradicted by the record.
#include "server/basis_cache.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "core/io/cloud_io.h"
#include "core/record_io.h"
#include "server/embed_service.h"
#include "server_test_util.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;
using testing::SmallParams;
using testing::SmoothSurfacePly;

double MaxDifference(const Eigen::MatrixXf& a, const Eigen::MatrixXf& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return std::numeric_limits<double>::infinity();
  return (a - b).cwiseAbs().maxCoeff();
}

class BasisCacheTest : public ::testing::Test {
 protected:
  // Embeds a 4,000-point surface (several patches) and loads what Verify
  // reads: the cache rows, the escrowed original and the escrowed record.
  void SetUp() override {
    WorkLimiter limiter(1);
    ServiceOptions options;
    options.core_threads = 2;
    EmbedService embed(f_.escrow(), &limiter, options);
    EmbedRequestData request;
    request.name = "surface.ply";
    request.params = SmallParams();
    auto embedded = embed.Embed(f_.Call(Role::kPipeline), request, SmoothSurfacePly(4000));
    ASSERT_TRUE(embedded.ok()) << embedded.status().ToString();
    asset_id_ = embedded->asset.asset.id;
    Status s = f_.escrow()->WithReadTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(entries_, tx.assets().ListPatchCache(asset_id_));
      return Status::Ok();
    });
    ASSERT_TRUE(s.ok()) << s.ToString();

    auto original_bytes = blobs().Get(embedded->asset.asset.original_blob);
    ASSERT_TRUE(original_bytes.ok()) << original_bytes.status().ToString();
    auto original = CloudFile::Parse(*original_bytes, CloudFormat::kPly);
    ASSERT_TRUE(original.ok()) << original.status().ToString();
    original_ = original->cloud();
    auto record_bytes = blobs().Get(embedded->asset.asset.record_blob);
    ASSERT_TRUE(record_bytes.ok()) << record_bytes.status().ToString();
    auto record = ParseRecord(*record_bytes);
    ASSERT_TRUE(record.ok()) << record.status().ToString();
    record_ = std::move(record).value();

    ASSERT_GE(record_.patches.size(), 2u);
    ASSERT_EQ(entries_.size(), record_.patches.size());
    ASSERT_EQ(record_.bases.size(), record_.patches.size());
    for (size_t i = 0; i < record_.patches.size(); ++i) stored_.push_back(Stored(i));
  }

  storage::BlobStore& blobs() { return f_.escrow()->blobs(); }

  // The cache blob of `patch`, as its cache row names it.
  std::string HashOf(size_t patch) const {
    for (const storage::PatchCacheEntry& e : entries_) {
      if (e.patch_index == static_cast<int64_t>(patch)) return e.blob_hash;
    }
    ADD_FAILURE() << "no cache row for patch " << patch;
    return "";
  }
  // The basis of `patch` as stored at Embed.
  PatchBasis Stored(size_t patch) {
    auto blob = blobs().Get(HashOf(patch));
    EXPECT_TRUE(blob.ok()) << blob.status().ToString();
    auto basis = ParseBasis(blob.ok() ? *blob : std::string());
    EXPECT_TRUE(basis.ok()) << basis.status().ToString();
    return basis.ok() ? std::move(basis).value() : PatchBasis{};
  }
  void MakeWritable(size_t patch) {
    std::filesystem::permissions(blobs().PathFor(HashOf(patch)),
                                 std::filesystem::perms::owner_write,
                                 std::filesystem::perm_options::add);
  }

  EscrowFixture f_;
  std::string asset_id_;
  std::vector<storage::PatchCacheEntry> entries_;
  PointCloud original_;
  EmbedRecord record_;
  std::vector<PatchBasis> stored_;  // each patch's basis as escrowed
};

TEST_F(BasisCacheTest, GoodCacheServesTheStoredBasesWithoutRecomputing) {
  // An empty "original": any recompute would fail (it does not match the
  // record), so success proves every basis came from its blob.
  const PointCloud nowhere;
  BasisCache cache(&blobs(), asset_id_, &nowhere, &record_, entries_);
  for (size_t i = 0; i < record_.patches.size(); ++i) {
    auto basis = cache.Get(i);
    ASSERT_TRUE(basis.ok()) << "patch " << i << ": " << basis.status().ToString();
    EXPECT_EQ(MaxDifference(basis->vectors, stored_[i].vectors), 0) << "patch " << i;
    EXPECT_EQ(basis->eigenvalues, stored_[i].eigenvalues) << "patch " << i;
  }
  EXPECT_TRUE(cache.Notes().empty());
  EXPECT_TRUE(cache.Repairs().empty());
}

TEST_F(BasisCacheTest, DeletedBlobIsRecomputedCheckedNotedAndRepaired) {
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  record_.bases.clear();  // as Verify does: the cache keeps the recorded eigenvalues
  ASSERT_TRUE(std::filesystem::remove(blobs().PathFor(HashOf(0))));

  auto basis = cache.Get(0);
  ASSERT_TRUE(basis.ok()) << basis.status().ToString();
  EXPECT_LT(MaxDifference(basis->vectors, stored_[0].vectors), 1e-4);
  auto other = cache.Get(1);  // untouched: from its blob
  ASSERT_TRUE(other.ok()) << other.status().ToString();

  EXPECT_EQ(cache.Notes(),
            std::vector<std::string>{"patch 0: eigenvector cache missing, recomputed and checked"});
  std::vector<BasisRepair> repairs = cache.Repairs();
  ASSERT_EQ(repairs.size(), 1u);
  EXPECT_EQ(repairs[0].patch, 0u);
  // The repair blob exists and holds the basis that was returned.
  auto blob = blobs().Get(repairs[0].blob_hash);
  ASSERT_TRUE(blob.ok()) << blob.status().ToString();
  auto repaired = ParseBasis(*blob);
  ASSERT_TRUE(repaired.ok()) << repaired.status().ToString();
  EXPECT_EQ(MaxDifference(repaired->vectors, basis->vectors), 0);
}

// Finding 8 of the reliability review: every recomputed patch hashed the
// whole original again (CheckRecord). The check now runs once per cache: a
// change to the original after the first recompute, in a point of another
// patch, is no longer seen by the second (before the fix, it failed with
// "original does not match the record").
TEST_F(BasisCacheTest, RegressionRecomputedPatchesCheckTheOriginalOnce) {
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  ASSERT_TRUE(std::filesystem::remove(blobs().PathFor(HashOf(0))));
  ASSERT_TRUE(std::filesystem::remove(blobs().PathFor(HashOf(1))));
  ASSERT_TRUE(cache.Get(0).ok());

  // Move one point of patch 0 by a hair: the cloud's digest changes, patch 1's
  // points do not.
  original_.positions(record_.patches[0][0], 0) += 1e-9;
  ASSERT_NE(PositionsDigest(original_.positions), record_.original_digest);
  auto basis = cache.Get(1);
  ASSERT_TRUE(basis.ok()) << basis.status().ToString();
  EXPECT_LT(MaxDifference(basis->vectors, stored_[1].vectors), 1e-4);
  EXPECT_EQ(cache.Repairs().size(), 2u);
}

TEST(BasisCacheCheckTest, AnOriginalThatDoesNotMatchFailsEveryRecompute) {
  // The check's failure is kept, not retried into a success.
  EmbedRecord record;
  record.point_count = 5;
  record.patches = {{0, 1}, {2, 3}};
  record.bases.resize(2);
  record.bases[0].eigenvalues = Eigen::VectorXd::Ones(1);
  record.bases[1].eigenvalues = Eigen::VectorXd::Ones(1);
  const PointCloud empty;
  testing::EscrowFixture f;
  BasisCache cache(&f.escrow()->blobs(), "ast_x", &empty, &record, {});
  for (size_t patch : {0u, 1u}) {
    auto basis = cache.Get(patch);
    ASSERT_FALSE(basis.ok());
    EXPECT_EQ(basis.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(basis.status().message().find("original has 0 points"), std::string::npos)
        << basis.status().ToString();
  }
}

TEST_F(BasisCacheTest, CorruptBlobIsRecomputed) {
  // One byte changed in the middle of patch 1's blob: the hash no longer matches.
  MakeWritable(1);
  const std::string path = blobs().PathFor(HashOf(1));
  {
    std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
    ASSERT_TRUE(file.good());
    file.seekg(0, std::ios::end);
    const std::streamoff middle = file.tellg() / 2;
    file.seekg(middle);
    char c = 0;
    file.get(c);
    file.seekp(middle);
    file.put(static_cast<char>(c ^ 0x5a));
  }
  ASSERT_FALSE(blobs().Get(HashOf(1)).ok());

  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  auto basis = cache.Get(1);
  ASSERT_TRUE(basis.ok()) << basis.status().ToString();
  EXPECT_LT(MaxDifference(basis->vectors, stored_[1].vectors), 1e-4);
  EXPECT_EQ(cache.Notes(),
            std::vector<std::string>{"patch 1: eigenvector cache corrupt, recomputed and checked"});
  ASSERT_EQ(cache.Repairs().size(), 1u);
  EXPECT_EQ(cache.Repairs()[0].patch, 1u);
  EXPECT_TRUE(blobs().Get(cache.Repairs()[0].blob_hash).ok());
}

TEST_F(BasisCacheTest, BlobOfAnotherPatchIsInconsistentAndRecomputed) {
  // Patch 0's row names patch 1's blob: well formed, but not patch 0's basis.
  for (storage::PatchCacheEntry& e : entries_) {
    if (e.patch_index == 0) e.blob_hash = HashOf(1);
  }
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  auto basis = cache.Get(0);
  ASSERT_TRUE(basis.ok()) << basis.status().ToString();
  EXPECT_LT(MaxDifference(basis->vectors, stored_[0].vectors), 1e-4);
  EXPECT_EQ(cache.Notes(), std::vector<std::string>{"patch 0: eigenvector cache inconsistent "
                                                    "with the record, recomputed and checked"});
}

TEST_F(BasisCacheTest, BasisNotMatchingTheRecordedEigenvaluesIsDataLoss) {
  // The record says patch 0 had another spectrum: neither the cached nor a
  // recomputed basis may be used.
  Eigen::VectorXd& recorded = record_.bases[0].eigenvalues;
  ASSERT_GT(recorded.size(), 0);
  recorded[recorded.size() - 1] *= 1 + 1e-4;
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  auto basis = cache.Get(0);
  EXPECT_EQ(basis.status().code(), StatusCode::kDataLoss) << basis.status().ToString();
  EXPECT_NE(basis.status().message().find("patch 0"), std::string::npos)
      << basis.status().ToString();
  EXPECT_TRUE(cache.Notes().empty());
  EXPECT_TRUE(cache.Repairs().empty());
  EXPECT_TRUE(cache.Get(1).ok());  // the other patches are unaffected
}

TEST_F(BasisCacheTest, WithoutRecordedEigenvaluesALostBlobIsDataLoss) {
  record_.bases.clear();  // a record with nothing to check a recompute against
  ASSERT_TRUE(std::filesystem::remove(blobs().PathFor(HashOf(0))));
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  EXPECT_EQ(cache.Get(0).status().code(), StatusCode::kDataLoss);
  EXPECT_TRUE(cache.Get(1).ok());  // a good blob is still used as it is
  EXPECT_TRUE(cache.Repairs().empty());
}

TEST_F(BasisCacheTest, PatchOutsideTheRecordIsInternal) {
  BasisCache cache(&blobs(), asset_id_, &original_, &record_, entries_);
  EXPECT_EQ(cache.Get(record_.patches.size()).status().code(), StatusCode::kInternal);
}

}  // namespace
}  // namespace pointmark::server
