// EmbedService on a real escrow and the real method, without gRPC.
#include "server/embed_service.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <mutex>
#include <set>

#include "core/record_io.h"
#include "server/admin_services.h"
#include "server_test_util.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;
using testing::SmallParams;
using testing::SmoothSurfacePly;

class EmbedServiceTest : public ::testing::Test {
 protected:
  EmbedServiceTest() : limiter_(2), service_(f_.escrow(), &limiter_, Options()) {}

  static ServiceOptions Options() {
    ServiceOptions o;
    o.max_points = 5000;
    o.core_threads = 2;
    return o;
  }
  static EmbedRequestData Request(std::string external_id = "") {
    EmbedRequestData r;
    r.name = "surface.ply";
    r.external_id = std::move(external_id);
    r.params = SmallParams();
    return r;
  }
  int64_t Count(const char* table) {
    int64_t n = -1;
    Status s = f_.escrow()->WithReadTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(n, tx.db().QueryInt64(std::string("SELECT COUNT(*) FROM ") + table));
      return Status::Ok();
    });
    EXPECT_TRUE(s.ok());
    return n;
  }

  EscrowFixture f_;
  WorkLimiter limiter_;
  EmbedService service_;
};

TEST_F(EmbedServiceTest, EmbedsAndEscrowsEverythingVerifyNeeds) {
  const std::string input = SmoothSurfacePly(4000);
  auto out = service_.Embed(f_.Call(Role::kPipeline), Request(), input);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  const storage::Asset& a = out->asset.asset;
  EXPECT_FALSE(out->reused);
  EXPECT_EQ(out->format, "ply");
  EXPECT_EQ(a.key_name, "default");
  EXPECT_EQ(a.key_version, 1);
  EXPECT_EQ(a.point_count, 4000);
  EXPECT_EQ(out->asset.params.bits, 16);
  EXPECT_GT(out->asset.distortion.rms, 0);

  // The marked file: same format and size, positions moved a little.
  auto marked = CloudFile::Parse(out->marked_bytes, CloudFormat::kPly);
  ASSERT_TRUE(marked.ok()) << marked.status().ToString();
  auto original = CloudFile::Parse(input, CloudFormat::kPly);
  ASSERT_TRUE(original.ok());
  ASSERT_EQ(marked->cloud().size(), 4000);
  double moved =
      (marked->cloud().positions - original->cloud().positions).rowwise().norm().maxCoeff();
  EXPECT_GT(moved, 0);
  EXPECT_LT(moved, 0.05);  // well below the surface's extent of ~1.4

  // Blobs named by content; the record parses and has the patch layout.
  storage::BlobStore& blobs = f_.escrow()->blobs();
  EXPECT_EQ(a.input_sha256, storage::Sha256Hex(input));
  EXPECT_EQ(a.original_blob, storage::Sha256Hex(input));
  EXPECT_EQ(a.marked_blob, storage::Sha256Hex(out->marked_bytes));
  auto stored_original = blobs.Get(a.original_blob);
  ASSERT_TRUE(stored_original.ok());
  EXPECT_EQ(*stored_original, input);
  auto record_bytes = blobs.Get(a.record_blob);
  ASSERT_TRUE(record_bytes.ok());
  auto record = ParseRecord(*record_bytes);
  ASSERT_TRUE(record.ok()) << record.status().ToString();
  EXPECT_EQ(record->point_count, 4000);
  ASSERT_GT(record->patches.size(), 1u);
  EXPECT_EQ(out->asset.patches, static_cast<int>(record->patches.size()));

  // One cache blob per patch, each a basis whose shape fits its patch.
  std::vector<storage::PatchCacheEntry> cache;
  ASSERT_TRUE(f_.escrow()
                  ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(cache, tx.assets().ListPatchCache(a.id));
                    return Status::Ok();
                  })
                  .ok());
  ASSERT_EQ(cache.size(), record->patches.size());
  for (size_t i = 0; i < cache.size(); ++i) {
    EXPECT_EQ(cache[i].patch_index, static_cast<int64_t>(i));
    auto bytes = blobs.Get(cache[i].blob_hash);
    ASSERT_TRUE(bytes.ok());
    auto basis = ParseBasis(*bytes);
    ASSERT_TRUE(basis.ok()) << basis.status().ToString();
    EXPECT_EQ(basis->vectors.rows(), static_cast<Eigen::Index>(record->patches[i].size()));
    EXPECT_EQ(basis->vectors.cols(), basis->eigenvalues.size());
  }
  EXPECT_EQ(Count("assets"), 1);
}

TEST_F(EmbedServiceTest, SameExternalIdAndBytesReturnsTheStoredResult) {
  const std::string input = SmoothSurfacePly(4000);
  auto first = service_.Embed(f_.Call(Role::kPipeline), Request("upload-42"), input);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  auto again = service_.Embed(f_.Call(Role::kAdmin), Request("upload-42"), input);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->reused);
  EXPECT_EQ(again->asset.asset.id, first->asset.asset.id);
  EXPECT_EQ(again->marked_bytes, first->marked_bytes);
  EXPECT_EQ(again->asset.patches, first->asset.patches);
  EXPECT_EQ(Count("assets"), 1);

  // Same id, other bytes: refused, nothing new stored.
  auto other =
      service_.Embed(f_.Call(Role::kPipeline), Request("upload-42"), SmoothSurfacePly(4000, 8));
  EXPECT_EQ(other.status().code(), StatusCode::kAlreadyExists);
  EXPECT_EQ(Count("assets"), 1);
}

// Issue 12: the same external id and bytes with another recipient, key or
// parameters returned the first copy, marked for someone else.
TEST_F(EmbedServiceTest, RegressionRetryWithAnotherRecipientKeyOrParamsIsRefused) {
  const std::string input = SmoothSurfacePly(4000);
  EmbedRequestData first = Request("upload-43");
  first.recipient = "alice";
  ASSERT_TRUE(service_.Embed(f_.Call(Role::kPipeline), first, input).ok());
  KeyAdmin keys(f_.escrow());
  ASSERT_TRUE(keys.Create(f_.Call(Role::kAdmin), "second").ok());
  const std::pair<const char*, std::function<void(EmbedRequestData&)>> changes[] = {
      {"recipient 'alice'", [](EmbedRequestData& r) { r.recipient = "bob"; }},
      {"key 'default'", [](EmbedRequestData& r) { r.key_name = "second"; }},
      {"params.strength", [](EmbedRequestData& r) { r.params.strength *= 2; }},
      {"params.bits", [](EmbedRequestData& r) { r.params.bits = 17; }},
  };
  for (const auto& [field, change] : changes) {
    EmbedRequestData retry = first;
    change(retry);
    auto r = service_.Embed(f_.Call(Role::kPipeline), retry, input);
    ASSERT_EQ(r.status().code(), StatusCode::kAlreadyExists) << field;
    EXPECT_NE(r.status().message().find(std::string("made with ") + field), std::string::npos)
        << r.status().ToString();
  }
  EXPECT_EQ(Count("assets"), 1);
  // The retry that repeats the request still gets the stored copy.
  auto again = service_.Embed(f_.Call(Role::kPipeline), first, input);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->reused);
}

// Issue 12: copies for two recipients were byte-identical. Now each Embed
// has its own nonce; a further copy reuses the first's eigenvector cache and
// derived blobs (no second basis in the escrow), and verifies as itself only.
TEST_F(EmbedServiceTest, RegressionCopiesForTwoRecipientsAreDistinctAndShareTheBases) {
  const std::string input = SmoothSurfacePly(4000);
  EmbedRequestData for_alice = Request();
  for_alice.recipient = "alice";
  EmbedRequestData for_bob = Request();
  for_bob.recipient = "bob";
  for_bob.params.strength *= 1.5;  // strength does not change the patching
  auto alice = service_.Embed(f_.Call(Role::kPipeline), for_alice, input);
  ASSERT_TRUE(alice.ok()) << alice.status().ToString();
  const int64_t blobs_after_first = Count("asset_patch_cache");
  auto bob = service_.Embed(f_.Call(Role::kPipeline), for_bob, input);
  ASSERT_TRUE(bob.ok()) << bob.status().ToString();
  EXPECT_NE(alice->marked_bytes, bob->marked_bytes);
  EXPECT_NE(alice->asset.asset.marked_blob, bob->asset.asset.marked_blob);
  EXPECT_TRUE(alice->source_copy_id.empty());
  EXPECT_EQ(bob->source_copy_id, alice->asset.asset.id);
  ASSERT_TRUE(alice->asset.asset.copy_nonce && bob->asset.asset.copy_nonce);
  EXPECT_NE(*alice->asset.asset.copy_nonce, *bob->asset.asset.copy_nonce);

  std::vector<storage::PatchCacheEntry> a_cache, b_cache;
  std::optional<std::string> a_features, b_features;
  ASSERT_TRUE(
      f_.escrow()
          ->WithReadTransaction([&](storage::Tx& tx) -> Status {
            PM_ASSIGN_OR_RETURN(a_cache, tx.assets().ListPatchCache(alice->asset.asset.id));
            PM_ASSIGN_OR_RETURN(b_cache, tx.assets().ListPatchCache(bob->asset.asset.id));
            PM_ASSIGN_OR_RETURN(
                a_features, tx.assets().GetDerived(alice->asset.asset.id,
                                                   storage::DerivedKind::kRegistrationFeatures));
            PM_ASSIGN_OR_RETURN(
                b_features, tx.assets().GetDerived(bob->asset.asset.id,
                                                   storage::DerivedKind::kRegistrationFeatures));
            return Status::Ok();
          })
          .ok());
  ASSERT_EQ(a_cache.size(), b_cache.size());
  for (size_t k = 0; k < a_cache.size(); ++k) EXPECT_EQ(a_cache[k].blob_hash, b_cache[k].blob_hash);
  EXPECT_EQ(a_features, b_features);
  EXPECT_EQ(Count("asset_patch_cache"), 2 * blobs_after_first);

  // Each copy's record carries its nonce; its own key and nonce find it.
  for (const EmbedOutcome* copy : {&*alice, &*bob}) {
    auto bytes = f_.escrow()->blobs().Get(copy->asset.asset.record_blob);
    ASSERT_TRUE(bytes.ok());
    auto record = ParseRecord(*bytes);
    ASSERT_TRUE(record.ok());
    ASSERT_TRUE(record->copy_nonce.has_value());
    EXPECT_EQ(ToHex(*record->copy_nonce), *copy->asset.asset.copy_nonce);
  }
}

TEST_F(EmbedServiceTest, BadInputIsRefusedAndNothingIsStored) {
  const std::string good = SmoothSurfacePly(4000);
  CallContext call = f_.Call(Role::kPipeline);
  struct Case {
    std::string what;
    std::string bytes;
    StatusCode code;
  };
  std::vector<Case> cases = {
      {"truncated ply", good.substr(0, good.size() / 2), StatusCode::kInvalidArgument},
      {"header only", good.substr(0, good.find("end_header") + 11), StatusCode::kInvalidArgument},
      {"huge declared count",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n" +
           std::string(120, '\0'),
       StatusCode::kInvalidArgument},
      {"nan coordinate",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
       "property float y\nproperty float z\nend_header\nnan 0 0\n",
       StatusCode::kInvalidArgument},
      {"too many points", SmoothSurfacePly(6000), StatusCode::kResourceExhausted},
      {"too few points", SmoothSurfacePly(300), StatusCode::kInvalidArgument},
  };
  for (const Case& c : cases) {
    auto out = service_.Embed(call, Request(), c.bytes);
    ASSERT_FALSE(out.ok()) << c.what;
    EXPECT_EQ(out.status().code(), c.code) << c.what << ": " << out.status().ToString();
  }
  EmbedRequestData bad_params = Request();
  bad_params.params.bits = 0;
  EXPECT_EQ(service_.Embed(call, bad_params, good).status().code(), StatusCode::kInvalidArgument);
  EmbedRequestData bad_format = Request();
  bad_format.format = "obj";
  EXPECT_EQ(service_.Embed(call, bad_format, good).status().code(), StatusCode::kInvalidArgument);
  EmbedRequestData no_key = Request();
  no_key.key_name = "nosuchkey";
  EXPECT_EQ(service_.Embed(call, no_key, good).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(Count("assets"), 0);
  EXPECT_EQ(Count("asset_patch_cache"), 0);
}

// Issue 14, finding 8: any client could ask for the paper's weak PRNG.
TEST_F(EmbedServiceTest, RegressionPaperPrngNeedsTheOperatorsConsent) {
  const std::string good = SmoothSurfacePly(4000);
  CallContext call = f_.Call(Role::kAdmin);
  EmbedRequestData paper = Request();
  paper.params.prng = PrngMode::kPaper;
  const Status refused = service_.Embed(call, paper, good).status();
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition) << refused.ToString();
  EXPECT_NE(refused.message().find("--allow-paper-prng"), std::string::npos) << refused.ToString();
  EXPECT_EQ(Count("assets"), 0);

  ServiceOptions allowed = Options();
  allowed.allow_paper_prng = true;
  EmbedService permissive(f_.escrow(), &limiter_, allowed);
  Result<EmbedOutcome> out = permissive.Embed(call, paper, good);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(out->asset.params.prng, PrngMode::kPaper);
}

TEST_F(EmbedServiceTest, CancelledCallStopsAndStoresNothing) {
  CallContext call = f_.Call(Role::kPipeline);
  call.cancelled = [] { return true; };
  auto out = service_.Embed(call, Request(), SmoothSurfacePly(4000));
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), StatusCode::kCancelled);
  EXPECT_EQ(Count("assets"), 0);
}

TEST_F(EmbedServiceTest, FailsClosedWhenTheAuditEntryCannotBeWritten) {
  // Make every audit insert abort, behind the escrow's back.
  {
    auto db = storage::Database::Open(f_.dir() + "/escrow/escrow.db");
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE(db->Exec("CREATE TRIGGER no_audit BEFORE INSERT ON audit_log "
                         "BEGIN SELECT RAISE(ABORT, 'audit is down'); END")
                    .ok());
  }
  auto out = service_.Embed(f_.Call(Role::kPipeline), Request(), SmoothSurfacePly(4000));
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(Count("assets"), 0);
  EXPECT_EQ(Count("asset_patch_cache"), 0);
}

TEST_F(EmbedServiceTest, ReportsProgressStages) {
  std::mutex mu;
  std::set<std::string> stages;
  CallContext call = f_.Call(Role::kPipeline);
  call.progress = [&](std::string_view stage, double fraction, std::string_view) {
    std::lock_guard lock(mu);
    EXPECT_GE(fraction, 0);
    EXPECT_LE(fraction, 1);
    stages.insert(std::string(stage));
  };
  ASSERT_TRUE(service_.Embed(call, Request(), SmoothSurfacePly(4000)).ok());
  EXPECT_TRUE(stages.count("parse"));
  EXPECT_TRUE(stages.count("store"));
}

}  // namespace
}  // namespace pointmark::server
