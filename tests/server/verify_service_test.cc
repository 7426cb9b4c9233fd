// VerifyService on a real escrow and the real method, without gRPC.
#include "server/verify_service.h"

#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "core/record_io.h"
#include "server/admin_services.h"
#include "server/embed_service.h"
#include "server_test_util.h"
#include "tests/core/test_clouds.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;
using testing::Query;
using testing::SmallParams;
using testing::SmoothSurfacePly;

// Routes spdlog's default logger into a string for the test's lifetime.
class LogCapture {
 public:
  LogCapture() : previous_(spdlog::default_logger()) {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(stream_);
    spdlog::set_default_logger(std::make_shared<spdlog::logger>("capture", sink));
  }
  ~LogCapture() { spdlog::set_default_logger(previous_); }
  std::string text() const { return stream_.str(); }

 private:
  std::ostringstream stream_;
  std::shared_ptr<spdlog::logger> previous_;
};

ServiceOptions Options() {
  ServiceOptions o;
  o.core_threads = 2;
  return o;
}

class VerifyServiceTest : public ::testing::Test {
 protected:
  VerifyServiceTest()
      : limiter_(2),
        embed_(f_.escrow(), &limiter_, Options()),
        verify_(f_.escrow(), &limiter_, Options()),
        claims_(f_.escrow(), Options()),
        keys_(f_.escrow()) {}

  // Embeds a 4,000-point surface; returns the outcome.
  EmbedOutcome EmbedSurface(uint32_t seed = 7) {
    EmbedRequestData r;
    r.name = "surface.ply";
    r.params = SmallParams();
    auto out = embed_.Embed(f_.Call(Role::kPipeline), r, SmoothSurfacePly(4000, seed));
    EXPECT_TRUE(out.ok()) << out.status().ToString();
    return out.ok() ? std::move(out).value() : EmbedOutcome{};
  }
  Result<VerifyOutcome> VerifyBytes(const std::string& asset_id, std::string bytes) {
    VerifyRequestData r;
    r.asset_id = asset_id;
    r.name = "suspect.ply";
    return verify_.Verify(f_.Call(Role::kLegal), r, std::move(bytes));
  }
  std::vector<storage::PatchCacheEntry> Cache(const std::string& asset_id) {
    std::vector<storage::PatchCacheEntry> cache;
    EXPECT_TRUE(f_.escrow()
                    ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                      PM_ASSIGN_OR_RETURN(cache, tx.assets().ListPatchCache(asset_id));
                      return Status::Ok();
                    })
                    .ok());
    return cache;
  }

  // The asset's registration-features row (asset_derived), if any.
  std::optional<std::string> FeaturesRow(const std::string& asset_id) {
    std::optional<std::string> hash;
    EXPECT_TRUE(f_.escrow()
                    ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                      PM_ASSIGN_OR_RETURN(
                          hash, tx.assets().GetDerived(
                                    asset_id, storage::DerivedKind::kRegistrationFeatures));
                      return Status::Ok();
                    })
                    .ok());
    return hash;
  }

  EscrowFixture f_;
  WorkLimiter limiter_;
  EmbedService embed_;
  VerifyService verify_;
  ClaimAdmin claims_;
  KeyAdmin keys_;
};

TEST_F(VerifyServiceTest, MarkedCopyIsPresentFromTheCacheAndTheClaimIsRecorded) {
  EmbedOutcome e = EmbedSurface();
  LogCapture log;
  auto v = VerifyBytes(e.asset.asset.id, e.marked_bytes);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->report.present);
  EXPECT_LE(v->report.p_value, 1e-6);
  EXPECT_TRUE(v->eigen_cache_used);
  EXPECT_TRUE(v->notes.empty());
  EXPECT_EQ(log.text().find("recomputing eigenvectors"), std::string::npos) << log.text();
  EXPECT_EQ(v->report.patches.size(), static_cast<size_t>(e.asset.patches));

  auto claim = claims_.Get(f_.Call(Role::kLegal), v->claim_id);
  ASSERT_TRUE(claim.ok()) << claim.status().ToString();
  EXPECT_EQ(claim->asset_id, e.asset.asset.id);
  EXPECT_EQ(claim->decision, storage::Decision::kPresent);
  EXPECT_EQ(claim->caller, f_.Call(Role::kLegal).caller.token_id);
  EXPECT_EQ(claim->suspect_sha256, v->suspect_sha256);
  EXPECT_DOUBLE_EQ(claim->c_hat, v->report.c_hat);
  EXPECT_NE(claim->report_json.find("\"decision\":\"present\""), std::string::npos);
}

TEST_F(VerifyServiceTest, OtherModelAndUnmarkedOriginalAreAbsent) {
  EmbedOutcome e = EmbedSurface();
  auto other = VerifyBytes(e.asset.asset.id, SmoothSurfacePly(4000, 99, 1.0));
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  EXPECT_FALSE(other->report.present);
  auto original = VerifyBytes(e.asset.asset.id, SmoothSurfacePly(4000));
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  EXPECT_FALSE(original->report.present);

  auto absent = claims_.List(f_.Call(Role::kLegal), Query("", "absent", 0));
  ASSERT_TRUE(absent.ok());
  EXPECT_EQ(absent->items.size(), 2u);
  auto for_asset = claims_.List(f_.Call(Role::kLegal), Query(e.asset.asset.id, "", 1));
  ASSERT_TRUE(for_asset.ok());
  EXPECT_EQ(for_asset->items.size(), 1u);
  EXPECT_FALSE(for_asset->next_page_token.empty());
}

TEST_F(VerifyServiceTest, MissingOrCorruptCacheIsRecomputedCheckedAndRepaired) {
  EmbedOutcome e = EmbedSurface();
  auto cache = Cache(e.asset.asset.id);
  ASSERT_GE(cache.size(), 2u);
  storage::BlobStore& blobs = f_.escrow()->blobs();
  // Patch 0's blob deleted, patch 1's overwritten with garbage.
  std::filesystem::remove(blobs.PathFor(cache[0].blob_hash));
  {
    std::filesystem::permissions(blobs.PathFor(cache[1].blob_hash),
                                 std::filesystem::perms::owner_write,
                                 std::filesystem::perm_options::add);
    std::ofstream corrupt(blobs.PathFor(cache[1].blob_hash), std::ios::binary | std::ios::trunc);
    corrupt << "not a basis";
  }
  {
    LogCapture log;
    auto v = VerifyBytes(e.asset.asset.id, e.marked_bytes);
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_TRUE(v->report.present);
    EXPECT_FALSE(v->eigen_cache_used);
    ASSERT_EQ(v->notes.size(), 2u);
    EXPECT_NE(v->notes[0].find("patch 0"), std::string::npos) << v->notes[0];
    EXPECT_NE(v->notes[1].find("patch 1"), std::string::npos) << v->notes[1];
    const std::string text = log.text();
    EXPECT_NE(text.find("recomputing eigenvectors for asset " + e.asset.asset.id + " patch 0"),
              std::string::npos)
        << text;
    EXPECT_NE(text.find("recomputing eigenvectors for asset " + e.asset.asset.id + " patch 1"),
              std::string::npos)
        << text;
  }
  // The cache was repaired: the next Verify needs no eigen solve.
  LogCapture log;
  auto again = VerifyBytes(e.asset.asset.id, e.marked_bytes);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->eigen_cache_used);
  EXPECT_EQ(log.text().find("recomputing"), std::string::npos) << log.text();
}

// Assets embedded before schema v2 have no registration features: the first
// Verify derives them from the original, says so, and records them with its
// claim; a damaged features blob is handled the same way.
TEST_F(VerifyServiceTest, MissingOrDamagedRegistrationFeaturesAreDerivedAndRecorded) {
  EmbedOutcome e = EmbedSurface();
  const std::string id = e.asset.asset.id;
  const std::optional<std::string> embedded = FeaturesRow(id);
  ASSERT_TRUE(embedded.has_value()) << "Embed stores the features";

  // A legacy asset: the row is gone.
  ASSERT_TRUE(f_.escrow()
                  ->WithTransaction([&](storage::Tx& tx) -> Status {
                    PM_RETURN_IF_ERROR(
                        tx.db().Exec("DELETE FROM asset_derived WHERE asset_id = '" + id + "'"));
                    return tx.audit().Append({"test", "Forget", id, "OK"}).status();
                  })
                  .ok());
  auto v = VerifyBytes(id, e.marked_bytes);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->report.present);
  ASSERT_EQ(v->notes.size(), 1u);
  EXPECT_EQ(v->notes[0], "registration features missing, derived from the original");
  const std::optional<std::string> derived = FeaturesRow(id);
  ASSERT_TRUE(derived.has_value()) << "recorded with the claim";
  EXPECT_EQ(*derived, *embedded) << "the same features, so the same blob";

  // A damaged blob.
  storage::BlobStore& blobs = f_.escrow()->blobs();
  std::filesystem::permissions(blobs.PathFor(*derived), std::filesystem::perms::owner_write,
                               std::filesystem::perm_options::add);
  {
    std::ofstream corrupt(blobs.PathFor(*derived), std::ios::binary | std::ios::trunc);
    corrupt << "not features";
  }
  auto damaged = VerifyBytes(id, e.marked_bytes);
  ASSERT_TRUE(damaged.ok()) << damaged.status().ToString();
  EXPECT_TRUE(damaged->report.present);
  ASSERT_EQ(damaged->notes.size(), 1u);
  EXPECT_EQ(damaged->notes[0], "registration features unreadable, derived from the original");

  auto clean = VerifyBytes(id, e.marked_bytes);
  ASSERT_TRUE(clean.ok()) << clean.status().ToString();
  EXPECT_TRUE(clean->notes.empty());
}

// Features escrowed before the own-surface reference (format version 1)
// work as they are; the first Verify adds the reference, says so, and
// records the new blob with its claim, which is the blob Embed writes now.
TEST_F(VerifyServiceTest, VersionOneFeaturesGetTheOwnSurfaceReferenceOnce) {
  EmbedOutcome e = EmbedSurface();
  const std::string id = e.asset.asset.id;
  const std::optional<std::string> embedded = FeaturesRow(id);
  ASSERT_TRUE(embedded.has_value());
  storage::BlobStore& blobs = f_.escrow()->blobs();
  auto bytes = blobs.Get(*embedded);
  ASSERT_TRUE(bytes.ok());
  const GlobalRegistrationOptions options;
  auto features = ParseFeatures(*bytes, options);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  ASSERT_GT(features->own_surface_offsets.rows(), 0) << "Embed keeps the reference";
  features->own_surface_offsets.resize(0, 3);
  auto legacy =
      blobs.Put(pointmark::testing::FeaturesAsVersionOne(SerializeFeatures(*features, options)));
  ASSERT_TRUE(legacy.ok());
  ASSERT_TRUE(f_.escrow()
                  ->WithTransaction([&](storage::Tx& tx) -> Status {
                    PM_RETURN_IF_ERROR(tx.assets().PutDerived(
                        id, storage::DerivedKind::kRegistrationFeatures, *legacy));
                    return tx.audit().Append({"test", "Downgrade", id, "OK"}).status();
                  })
                  .ok());

  auto v = VerifyBytes(id, e.marked_bytes);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->report.present);
  ASSERT_EQ(v->notes.size(), 1u);
  EXPECT_EQ(v->notes[0], "own-surface reference added to the registration features");
  EXPECT_EQ(FeaturesRow(id), embedded) << "the same features and reference, so the same blob";
  auto again = VerifyBytes(id, e.marked_bytes);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->notes.empty());
  EXPECT_EQ(again->report.p_value, v->report.p_value);
}

// Issue 14, finding 2: Verify read the escrowed original before it took a
// worker slot, so every call queued for a slot held an original in memory as
// well as its upload. Now a queued call has read nothing: an asset whose
// original blob is gone waits for its slot (deadline) instead of failing
// with DATA_LOSS at once.
TEST_F(VerifyServiceTest, RegressionTheEscrowedOriginalIsReadOnlyUnderAWorkerSlot) {
  EmbedOutcome e = EmbedSurface();
  std::filesystem::remove(f_.escrow()->blobs().PathFor(e.asset.asset.original_blob));
  WorkLimiter one(1);
  VerifyService verify(f_.escrow(), &one, Options());
  VerifyRequestData r;
  r.asset_id = e.asset.asset.id;
  r.name = "suspect.ply";
  {
    Result<WorkLimiter::Slot> held = one.TryAcquire();
    ASSERT_TRUE(held.ok());
    CallContext call = f_.Call(Role::kLegal);
    call.deadline = std::chrono::system_clock::now() + std::chrono::milliseconds(300);
    const Status queued = verify.Verify(call, r, SmoothSurfacePly(4000, 8)).status();
    EXPECT_EQ(queued.code(), StatusCode::kDeadlineExceeded) << queued.ToString();
  }
  const Status served = verify.Verify(f_.Call(Role::kLegal), r, SmoothSurfacePly(4000, 8)).status();
  EXPECT_EQ(served.code(), StatusCode::kDataLoss) << served.ToString();
}

TEST_F(VerifyServiceTest, DisabledKeyVersionIsRefusedUntilEnabled) {
  EmbedOutcome e = EmbedSurface();
  CallContext admin = f_.Call(Role::kAdmin);
  ASSERT_TRUE(keys_.Rotate(admin, "default").ok());
  ASSERT_TRUE(keys_.SetEnabled(admin, "default", 1, false).ok());
  auto refused = VerifyBytes(e.asset.asset.id, e.marked_bytes);
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition)
      << refused.status().ToString();
  ASSERT_TRUE(keys_.SetEnabled(admin, "default", 1, true).ok());
  auto ok = VerifyBytes(e.asset.asset.id, e.marked_bytes);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_TRUE(ok->report.present);
}

TEST_F(VerifyServiceTest, BadRequestsAreRefusedWithoutAClaim) {
  EmbedOutcome e = EmbedSurface();
  EXPECT_EQ(VerifyBytes("ast_0000000000000000", e.marked_bytes).status().code(),
            StatusCode::kNotFound);
  EXPECT_EQ(VerifyBytes("", e.marked_bytes).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(VerifyBytes(e.asset.asset.id, e.marked_bytes.substr(0, 500)).status().code(),
            StatusCode::kInvalidArgument);
  VerifyRequestData r;
  r.asset_id = e.asset.asset.id;
  r.p_threshold = 1.5;
  EXPECT_EQ(verify_.Verify(f_.Call(Role::kLegal), r, e.marked_bytes).status().code(),
            StatusCode::kInvalidArgument);
  auto claims = claims_.List(f_.Call(Role::kLegal), {});
  ASSERT_TRUE(claims.ok());
  EXPECT_TRUE(claims->items.empty());
}

// The eigenvector cache's size budget (ServiceOptions::basis_cache_budget_bytes).
class BasisCacheBudgetTest : public ::testing::Test {
 protected:
  BasisCacheBudgetTest() : limiter_(2) {}
  ServiceOptions WithBudget(int64_t bytes) {
    ServiceOptions o = Options();
    o.basis_cache_budget_bytes = bytes;
    return o;
  }
  EmbedOutcome Embed(EmbedService& embed, uint32_t seed) {
    EmbedRequestData r;
    r.name = "surface.ply";
    r.params = SmallParams();
    auto out = embed.Embed(f_.Call(Role::kPipeline), r, SmoothSurfacePly(4000, seed));
    EXPECT_TRUE(out.ok()) << out.status().ToString();
    return out.ok() ? std::move(out).value() : EmbedOutcome{};
  }
  VerifyOutcome Verify(VerifyService& verify, const EmbedOutcome& e) {
    VerifyRequestData r;
    r.asset_id = e.asset.asset.id;
    r.name = "suspect.ply";
    auto out = verify.Verify(f_.Call(Role::kLegal), r, e.marked_bytes);
    EXPECT_TRUE(out.ok()) << out.status().ToString();
    return out.ok() ? std::move(out).value() : VerifyOutcome{};
  }
  // The asset's cache rows and their bytes.
  std::pair<size_t, int64_t> Cached(const std::string& asset_id) {
    std::vector<storage::PatchCacheEntry> rows;
    EXPECT_TRUE(f_.escrow()
                    ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                      PM_ASSIGN_OR_RETURN(rows, tx.assets().ListPatchCache(asset_id));
                      return Status::Ok();
                    })
                    .ok());
    int64_t bytes = 0;
    for (const auto& r : rows) bytes += r.bytes.value_or(0);
    return {rows.size(), bytes};
  }

  EscrowFixture f_;
  WorkLimiter limiter_;
};

TEST_F(BasisCacheBudgetTest, WithTheCacheOffEmbedKeepsNoBasesAndVerifyRecomputesThem) {
  EmbedService embed(f_.escrow(), &limiter_, WithBudget(0));
  VerifyService verify(f_.escrow(), &limiter_, WithBudget(0));
  EmbedOutcome e = Embed(embed, 7);
  ASSERT_GE(e.asset.patches, 2);
  EXPECT_EQ(Cached(e.asset.asset.id).first, 0u);
  for (int i = 0; i < 2; ++i) {  // nothing is written back: every Verify recomputes
    VerifyOutcome v = Verify(verify, e);
    EXPECT_TRUE(v.report.present);
    EXPECT_FALSE(v.eigen_cache_used);
    ASSERT_EQ(v.notes.size(), static_cast<size_t>(e.asset.patches));
    EXPECT_NE(v.notes[0].find("eigenvector cache off, recomputed and checked"), std::string::npos)
        << v.notes[0];
    EXPECT_EQ(Cached(e.asset.asset.id).first, 0u);
  }
}

TEST_F(BasisCacheBudgetTest, ABudgetKeepsTheMostRecentlyUsedAssetsCaches) {
  EmbedService unlimited(f_.escrow(), &limiter_, WithBudget(-1));
  EmbedOutcome a = Embed(unlimited, 7);
  const auto [a_rows, a_bytes] = Cached(a.asset.asset.id);
  ASSERT_GT(a_rows, 0u);
  ASSERT_GT(a_bytes, 0);
  // Room for one such asset's cache, not two.
  const int64_t budget = a_bytes + a_bytes / 2;
  EmbedService embed(f_.escrow(), &limiter_, WithBudget(budget));
  VerifyService verify(f_.escrow(), &limiter_, WithBudget(budget));
  EmbedOutcome b = Embed(embed, 8);
  EXPECT_EQ(Cached(a.asset.asset.id).first, 0u) << "the least recently used cache goes first";
  EXPECT_GT(Cached(b.asset.asset.id).first, 0u);

  VerifyOutcome miss = Verify(verify, a);  // recomputed, cached again; b's dropped
  EXPECT_TRUE(miss.report.present);
  EXPECT_FALSE(miss.eigen_cache_used);
  EXPECT_EQ(Cached(a.asset.asset.id), std::make_pair(a_rows, a_bytes));
  EXPECT_EQ(Cached(b.asset.asset.id).first, 0u);
  VerifyOutcome hit = Verify(verify, a);
  EXPECT_TRUE(hit.report.present);
  EXPECT_TRUE(hit.eigen_cache_used);
  EXPECT_TRUE(hit.notes.empty());
  EXPECT_DOUBLE_EQ(hit.report.c_hat, miss.report.c_hat);  // the same bases either way
  int64_t total = -1;
  ASSERT_TRUE(f_.escrow()
                  ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(total, tx.assets().CacheBytes());
                    return Status::Ok();
                  })
                  .ok());
  EXPECT_LE(total, budget);
}

}  // namespace
}  // namespace pointmark::server
