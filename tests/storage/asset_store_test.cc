#include "storage/asset_store.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::FakeHash;
using testing::TempDir;

NewAsset MakeAsset(int i, const std::string& recipient = "acme") {
  NewAsset a;
  a.name = "asset " + std::to_string(i);
  a.recipient = recipient;
  a.input_format = "ply";
  a.input_sha256 = FakeHash(1000 + i);
  a.original_blob = FakeHash(2000 + i);
  a.marked_blob = FakeHash(3000 + i);
  a.record_blob = FakeHash(4000 + i);
  a.key_name = "brand";
  a.key_version = 1;
  a.params_json = R"({"m":3})";
  a.point_count = 100 + i;
  return a;
}

class AssetStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    escrow_ = testing::OpenEscrow(dir_.path(), clock_);
    PM_ASSERT_OK(Write([](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("brand").status());
      return tx.keys().Create("other").status();
    }));
  }
  Status Write(const std::function<Status(Tx&)>& fn) {
    return escrow_->WithTransaction([&](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(fn(tx));
      return tx.audit().Append({"test", "AssetOp", "", "OK"}).status();
    });
  }
  Result<CreateAssetResult> Create(const NewAsset& a) {
    Result<CreateAssetResult> out = Internal("unset");
    Status s = Write([&](Tx& tx) {
      out = tx.assets().Create(a);
      return out.status();
    });
    if (!s.ok()) return s;
    return out;
  }

  TempDir dir_;
  FakeClock clock_;
  std::unique_ptr<Escrow> escrow_;
};

TEST_F(AssetStoreTest, CreateAndGetRoundTrip) {
  NewAsset a = MakeAsset(1);
  a.external_id = "upload-1";
  a.distortion_json = R"({"snr_db":61.2})";
  Result<CreateAssetResult> c = Create(a);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_TRUE(c->created);
  EXPECT_EQ(c->asset.id.rfind("ast_", 0), 0u);
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(Asset got, tx.assets().Get(c->asset.id));
    EXPECT_EQ(got.id, c->asset.id);
    EXPECT_EQ(got.external_id, a.external_id);
    EXPECT_EQ(got.name, a.name);
    EXPECT_EQ(got.recipient, a.recipient);
    EXPECT_EQ(got.input_format, a.input_format);
    EXPECT_EQ(got.input_sha256, a.input_sha256);
    EXPECT_EQ(got.original_blob, a.original_blob);
    EXPECT_EQ(got.marked_blob, a.marked_blob);
    EXPECT_EQ(got.record_blob, a.record_blob);
    EXPECT_EQ(got.key_name, a.key_name);
    EXPECT_EQ(got.key_version, a.key_version);
    EXPECT_EQ(got.params_json, a.params_json);
    EXPECT_EQ(got.distortion_json, a.distortion_json);
    EXPECT_EQ(got.point_count, a.point_count);
    EXPECT_EQ(got.created_at_us, c->asset.created_at_us);
    EXPECT_EQ(tx.assets().Get("ast_nope").status().code(), StatusCode::kNotFound);
    return Status::Ok();
  }));
}

TEST_F(AssetStoreTest, ExternalIdIsIdempotent) {
  NewAsset a = MakeAsset(1);
  a.external_id = "upload-7";
  Result<CreateAssetResult> first = Create(a);
  ASSERT_TRUE(first.ok());
  NewAsset repeat = a;
  repeat.name = "renamed but same bytes";
  Result<CreateAssetResult> second = Create(repeat);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_FALSE(second->created);
  EXPECT_EQ(second->asset.id, first->asset.id);
  EXPECT_EQ(second->asset.name, a.name);  // the stored asset, not the new request

  NewAsset different = a;
  different.input_sha256 = FakeHash(999999);
  EXPECT_EQ(Create(different).status().code(), StatusCode::kAlreadyExists);

  // Without an external id there is no deduplication.
  EXPECT_TRUE(Create(MakeAsset(1))->created);
  EXPECT_TRUE(Create(MakeAsset(1))->created);
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::optional<Asset> found, tx.assets().FindByExternalId("upload-7"));
    EXPECT_TRUE(found.has_value());
    PM_ASSIGN_OR_RETURN(std::optional<Asset> none, tx.assets().FindByExternalId("upload-8"));
    EXPECT_FALSE(none.has_value());
    PM_ASSIGN_OR_RETURN(int64_t n, tx.db().QueryInt64("SELECT COUNT(*) FROM assets"));
    EXPECT_EQ(n, 3);
    return Status::Ok();
  }));
}

// Issue 12: a retry that names an earlier asset by external id but asks for
// another copy (recipient, key, parameters) was answered with the first copy.
TEST_F(AssetStoreTest, RegressionRetryForAnotherRecipientKeyOrParamsIsRefused) {
  NewAsset a = MakeAsset(1);
  a.external_id = "upload-9";
  ASSERT_TRUE(Create(a).ok());
  const std::pair<const char*, std::function<void(NewAsset&)>> changes[] = {
      {"recipient", [](NewAsset& r) { r.recipient = "bob"; }},
      {"key", [](NewAsset& r) { r.key_name = "other"; }},
      {"params", [](NewAsset& r) { r.params_json = R"({"m":4})"; }},
      {"input sha256", [](NewAsset& r) { r.input_sha256 = FakeHash(424242); }},
  };
  for (const auto& [field, change] : changes) {
    NewAsset retry = a;
    change(retry);
    Result<CreateAssetResult> r = Create(retry);
    ASSERT_EQ(r.status().code(), StatusCode::kAlreadyExists) << field;
    EXPECT_NE(r.status().message().find(std::string("made with ") + field), std::string::npos)
        << r.status().ToString();
  }
  // A retry after a key rotation (same key name, newer version) is the same request.
  NewAsset rotated = a;
  PM_ASSERT_OK(Write([](Tx& tx) { return tx.keys().Rotate("brand").status(); }));
  rotated.key_version = 2;
  Result<CreateAssetResult> same = Create(rotated);
  ASSERT_TRUE(same.ok()) << same.status().ToString();
  EXPECT_FALSE(same->created);
}

TEST_F(AssetStoreTest, CopiesOfOneOriginalAreListedWithTheirNonces) {
  NewAsset first = MakeAsset(1, "alice");
  first.copy_nonce = std::string(32, 'a');
  NewAsset second = MakeAsset(2, "bob");
  second.original_blob = first.original_blob;
  second.copy_nonce = std::string(32, 'b');
  NewAsset legacy = MakeAsset(3, "carol");
  legacy.original_blob = first.original_blob;  // made before schema v3: no nonce
  NewAsset unrelated = MakeAsset(4, "dave");
  for (const NewAsset* a : {&first, &unrelated, &second, &legacy}) ASSERT_TRUE(Create(*a).ok());
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<Asset> copies, tx.assets().ListCopies(first.original_blob));
    EXPECT_EQ(copies.size(), 3u);
    if (copies.size() == 3) {
      EXPECT_EQ(copies[0].recipient, "alice");
      EXPECT_EQ(copies[0].copy_nonce, first.copy_nonce);
      EXPECT_EQ(copies[1].recipient, "bob");
      EXPECT_EQ(copies[1].copy_nonce, second.copy_nonce);
      EXPECT_EQ(copies[2].recipient, "carol");
      EXPECT_FALSE(copies[2].copy_nonce.has_value());
    }
    PM_ASSIGN_OR_RETURN(std::vector<Asset> none, tx.assets().ListCopies(FakeHash(1)));
    EXPECT_TRUE(none.empty());
    return Status::Ok();
  }));
  NewAsset bad = MakeAsset(5);
  bad.copy_nonce = "XYZ";
  EXPECT_EQ(Create(bad).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(AssetStoreTest, ValidatesFieldsAndKey) {
  NewAsset a = MakeAsset(1);
  a.marked_blob = "not a hash";
  EXPECT_EQ(Create(a).status().code(), StatusCode::kInvalidArgument);
  a = MakeAsset(1);
  a.key_version = 2;
  EXPECT_EQ(Create(a).status().code(), StatusCode::kFailedPrecondition);
  a = MakeAsset(1);
  a.point_count = -1;
  EXPECT_EQ(Create(a).status().code(), StatusCode::kInvalidArgument);
  a = MakeAsset(1);
  a.external_id = "";
  EXPECT_EQ(Create(a).status().code(), StatusCode::kInvalidArgument);
}

// Paging with every page size from 1 to n+1, with and without filters, and
// with rows inserted between pages: each row existing at the start is seen
// exactly once, in creation order.
TEST_F(AssetStoreTest, PaginationVisitsEveryRowOnce) {
  std::vector<Asset> created;
  for (int i = 0; i < 23; ++i) {
    NewAsset a = MakeAsset(i, i % 3 == 0 ? "acme" : "globex");
    if (i % 4 == 0) a.key_name = "other";
    Result<CreateAssetResult> c = Create(a);
    ASSERT_TRUE(c.ok());
    created.push_back(c->asset);
  }
  struct Filter {
    std::optional<std::string> recipient, key_name;
  };
  for (const Filter& f :
       {Filter{}, Filter{"acme", {}}, Filter{{}, "other"}, Filter{"globex", "brand"}}) {
    std::vector<std::string> expected;
    for (const Asset& a : created) {
      if ((!f.recipient || a.recipient == *f.recipient) &&
          (!f.key_name || a.key_name == *f.key_name)) {
        expected.push_back(a.id);
      }
    }
    for (int page_size = 1; page_size <= 24; ++page_size) {
      std::vector<std::string> seen;
      std::string token;
      int pages = 0;
      do {
        ListAssetsOptions o;
        o.page_size = page_size;
        o.page_token = token;
        o.recipient = f.recipient;
        o.key_name = f.key_name;
        Result<Page<Asset>> page = Internal("unset");
        PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) {
          page = tx.assets().List(o);
          return page.status();
        }));
        EXPECT_LE(static_cast<int>(page->items.size()), page_size);
        for (const Asset& a : page->items) seen.push_back(a.id);
        token = page->next_page_token;
        ASSERT_LE(++pages, 30);
      } while (!token.empty());
      EXPECT_EQ(seen, expected) << "page_size " << page_size;
    }
  }
}

TEST_F(AssetStoreTest, PaginationIsStableUnderConcurrentInserts) {
  std::vector<std::string> before;
  for (int i = 0; i < 10; ++i) before.push_back(Create(MakeAsset(i))->asset.id);
  std::vector<std::string> seen;
  std::string token;
  int inserted = 0;
  do {
    ListAssetsOptions o;
    o.page_size = 3;
    o.page_token = token;
    Result<Page<Asset>> page = Internal("unset");
    PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) {
      page = tx.assets().List(o);
      return page.status();
    }));
    for (const Asset& a : page->items) seen.push_back(a.id);
    token = page->next_page_token;
    if (inserted < 4) {
      ASSERT_TRUE(Create(MakeAsset(100 + inserted++)).ok());
    }
  } while (!token.empty());
  std::set<std::string> unique(seen.begin(), seen.end());
  EXPECT_EQ(unique.size(), seen.size());  // no duplicates
  for (const std::string& id : before) EXPECT_EQ(unique.count(id), 1u);
}

TEST_F(AssetStoreTest, BadPageArguments) {
  PM_ASSERT_OK(escrow_->WithReadTransaction([](Tx& tx) {
    ListAssetsOptions o;
    o.page_size = -1;
    EXPECT_EQ(tx.assets().List(o).status().code(), StatusCode::kInvalidArgument);
    o.page_size = 5;
    o.page_token = "garbage!";
    EXPECT_EQ(tx.assets().List(o).status().code(), StatusCode::kInvalidArgument);
    o.page_token = EncodePageToken("claim", 3);  // a token of another list
    EXPECT_EQ(tx.assets().List(o).status().code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(*EffectivePageSize(0), kDefaultPageSize);
    EXPECT_EQ(*EffectivePageSize(1 << 20), kMaxPageSize);
    return Status::Ok();
  }));
}

TEST_F(AssetStoreTest, PatchCacheAndReferencedBlobs) {
  const Asset a = Create(MakeAsset(1))->asset;
  PM_ASSERT_OK(Write([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(a.id, 2, FakeHash(52)));
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(a.id, 0, FakeHash(50)));
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(a.id, 2, FakeHash(53)));  // replaces
    EXPECT_EQ(tx.assets().PutPatchCache("ast_nope", 0, FakeHash(1)).code(),
              StatusCode::kFailedPrecondition);
    EXPECT_EQ(tx.assets().PutPatchCache(a.id, -1, FakeHash(1)).code(),
              StatusCode::kInvalidArgument);
    return Status::Ok();
  }));
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<PatchCacheEntry> cache, tx.assets().ListPatchCache(a.id));
    EXPECT_EQ(cache.size(), 2u);
    EXPECT_EQ(cache[0].patch_index, 0);
    EXPECT_EQ(cache[0].blob_hash, FakeHash(50));
    EXPECT_EQ(cache[1].blob_hash, FakeHash(53));
    PM_ASSIGN_OR_RETURN(std::vector<std::string> refs, tx.assets().ReferencedBlobs());
    std::set<std::string> got(refs.begin(), refs.end());
    EXPECT_EQ(got, (std::set<std::string>{a.original_blob, a.marked_blob, a.record_blob,
                                          FakeHash(50), FakeHash(53)}));
    return Status::Ok();
  }));
}

TEST_F(AssetStoreTest, DerivedRowsPerKindAndReferencedBlobs) {
  const Asset a = Create(MakeAsset(1))->asset;
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(auto none,
                        tx.assets().GetDerived(a.id, DerivedKind::kRegistrationFeatures));
    EXPECT_FALSE(none.has_value());
    return Status::Ok();
  }));
  PM_ASSERT_OK(Write([&](Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(
        tx.assets().PutDerived(a.id, DerivedKind::kRegistrationFeatures, FakeHash(60)));
    PM_RETURN_IF_ERROR(tx.assets().PutDerived(a.id, DerivedKind::kIdentifySignature, FakeHash(61)));
    PM_RETURN_IF_ERROR(tx.assets().PutDerived(a.id, DerivedKind::kRegistrationFeatures,
                                              FakeHash(62)));  // replaces
    EXPECT_EQ(
        tx.assets().PutDerived("ast_nope", DerivedKind::kIdentifySignature, FakeHash(1)).code(),
        StatusCode::kFailedPrecondition);
    EXPECT_EQ(tx.assets().PutDerived(a.id, DerivedKind::kIdentifySignature, "xyz").code(),
              StatusCode::kInvalidArgument);
    return Status::Ok();
  }));
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(auto features,
                        tx.assets().GetDerived(a.id, DerivedKind::kRegistrationFeatures));
    EXPECT_EQ(features, FakeHash(62));
    PM_ASSIGN_OR_RETURN(auto signature,
                        tx.assets().GetDerived(a.id, DerivedKind::kIdentifySignature));
    EXPECT_EQ(signature, FakeHash(61));
    PM_ASSIGN_OR_RETURN(std::vector<std::string> refs, tx.assets().ReferencedBlobs());
    std::set<std::string> got(refs.begin(), refs.end());
    EXPECT_EQ(got, (std::set<std::string>{a.original_blob, a.marked_blob, a.record_blob,
                                          FakeHash(61), FakeHash(62)}));
    return Status::Ok();
  }));
  EXPECT_EQ(DerivedKindName(DerivedKind::kRegistrationFeatures), "registration_features");
  EXPECT_EQ(DerivedKindName(DerivedKind::kIdentifySignature), "identify_signature");
}

// The cache budget's eviction: whole assets, least recently used first (an
// asset never touched counts from its creation), until the rest fits; rows
// of unknown size (before schema v5) count 0 bytes.
TEST_F(AssetStoreTest, CacheEvictionDropsTheLeastRecentlyUsedAssetsUntilTheBudgetHolds) {
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i) {
    Result<CreateAssetResult> c = Create(MakeAsset(10 + i));
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    ids.push_back(c->asset.id);
    clock_.Advance(1000);
  }
  PM_ASSERT_OK(Write([&](Tx& tx) -> Status {
    for (int i = 0; i < 3; ++i) {
      for (int patch = 0; patch < 2; ++patch) {
        PM_RETURN_IF_ERROR(
            tx.assets().PutPatchCache(ids[i], patch, testing::FakeHash(100 * i + patch), 100));
      }
    }
    // A row from before schema v5: no size.
    return tx.assets().PutPatchCache(ids[3], 0, testing::FakeHash(999));
  }));
  clock_.Advance(1000);
  PM_ASSERT_OK(Write([&](Tx& tx) { return tx.assets().TouchCache(ids[0]); }));  // 0 is now newest
  std::vector<std::string> evicted;
  PM_ASSERT_OK(Write([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(int64_t total, tx.assets().CacheBytes());
    EXPECT_EQ(total, 600);
    PM_ASSIGN_OR_RETURN(std::vector<std::string> none, tx.assets().EvictCaches(600));
    EXPECT_TRUE(none.empty());
    PM_ASSIGN_OR_RETURN(evicted, tx.assets().EvictCaches(250));
    return Status::Ok();
  }));
  // Oldest first: 1 (created before 2, never touched), then 2; 0 was touched
  // last and 200 bytes fit; 3's sizeless row was never needed.
  EXPECT_EQ(evicted, (std::vector<std::string>{ids[1], ids[2]}));
  PM_ASSERT_OK(Write([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(int64_t total, tx.assets().CacheBytes());
    EXPECT_EQ(total, 200);
    for (int i = 0; i < 4; ++i) {
      PM_ASSIGN_OR_RETURN(std::vector<PatchCacheEntry> rows, tx.assets().ListPatchCache(ids[i]));
      EXPECT_EQ(rows.size(), i == 0 ? 2u : i == 3 ? 1u : 0u) << i;
    }
    // Budget 0: everything goes, still oldest first (3 is older than 0's use).
    PM_ASSIGN_OR_RETURN(std::vector<std::string> all, tx.assets().EvictCaches(0));
    EXPECT_EQ(all, (std::vector<std::string>{ids[3], ids[0]}));
    EXPECT_EQ(tx.assets().EvictCaches(-1).status().code(), StatusCode::kInvalidArgument);
    return Status::Ok();
  }));
}

}  // namespace
}  // namespace pointmark::storage
