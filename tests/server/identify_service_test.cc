// IdentifyService on a real escrow of several embedded assets, with the real
// ranking (core/identify) and the real method, without gRPC.
#include "server/identify_service.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "server/admin_services.h"
#include "server/embed_service.h"
#include "server/roles.h"
#include "server_test_util.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::BumpyBlobPly;
using testing::CroppedAndMovedPly;
using testing::EscrowFixture;
using testing::SmallParams;

constexpr int kAssets = 5;
constexpr int kPoints = 5000;

ServiceOptions Options() {
  ServiceOptions o;
  o.core_threads = 2;
  return o;
}

std::unique_ptr<IdentifyService> MakeIdentify(storage::Escrow* escrow, WorkLimiter* limiter,
                                              VerifyService* verify,
                                              const ServiceOptions& options = Options()) {
  AssetIndexOptions index = IdentifyService::DefaultIndexOptions(options);
  // A ranking budget no run reaches, even under the sanitizers: the ranking
  // must not depend on the machine's speed. (Candidates that are not the
  // source still spend their registration's budget; it decides nothing.)
  index.time_budget_seconds = 300;
  auto made = IdentifyService::Create(escrow, limiter, verify, options, index);
  EXPECT_TRUE(made.ok()) << made.status().ToString();
  return made.ok() ? std::move(made).value() : nullptr;
}

// Counts of the escrow's rows, for "one claim per call" and "audited".
int64_t Count(storage::Escrow* escrow, const std::string& table) {
  int64_t n = -1;
  EXPECT_TRUE(escrow
                  ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(n, tx.db().QueryInt64("SELECT COUNT(*) FROM " + table));
                    return Status::Ok();
                  })
                  .ok());
  return n;
}

std::optional<std::string> SignatureRow(storage::Escrow* escrow, const std::string& asset_id) {
  std::optional<std::string> hash;
  EXPECT_TRUE(escrow
                  ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(
                        hash,
                        tx.assets().GetDerived(asset_id, storage::DerivedKind::kIdentifySignature));
                    return Status::Ok();
                  })
                  .ok());
  return hash;
}

bool AnyNoteHas(const std::vector<std::string>& notes, const std::string& text) {
  return std::any_of(notes.begin(), notes.end(),
                     [&](const std::string& n) { return n.find(text) != std::string::npos; });
}

std::string Joined(const std::vector<std::string>& notes) {
  std::string out;
  for (const std::string& n : notes) out += n + "\n";
  return out;
}

// An escrow with kAssets distinct bumpy shapes embedded through EmbedService
// (what Embed stores, the signature rows included).
class IdentifyServiceTest : public ::testing::Test {
 protected:
  IdentifyServiceTest()
      : limiter_(2),
        embed_(f_.escrow(), &limiter_, Options()),
        verify_(f_.escrow(), &limiter_, Options()),
        claims_(f_.escrow(), Options()) {
    for (int i = 0; i < kAssets; ++i) {
      EmbedRequestData r;
      r.name = "blob-" + std::to_string(i) + ".ply";
      r.params = SmallParams();
      auto out = embed_.Embed(f_.Call(Role::kPipeline), r,
                              BumpyBlobPly(kPoints, 100 + static_cast<uint32_t>(i)));
      EXPECT_TRUE(out.ok()) << out.status().ToString();
      if (out.ok()) assets_.push_back(std::move(out).value());
    }
    identify_ = MakeIdentify(f_.escrow(), &limiter_, &verify_);
  }

  Result<IdentifyOutcome> Identify(std::string bytes, int top_k = 5) {
    IdentifyRequestData r;
    r.name = "suspect.ply";
    r.top_k = top_k;
    return identify_->Identify(f_.Call(Role::kLegal), r, std::move(bytes));
  }
  const std::string& Id(int i) const { return assets_[static_cast<size_t>(i)].asset.asset.id; }

  EscrowFixture f_;
  WorkLimiter limiter_;
  EmbedService embed_;
  VerifyService verify_;
  ClaimAdmin claims_;
  std::vector<EmbedOutcome> assets_;
  std::unique_ptr<IdentifyService> identify_;
};

TEST_F(IdentifyServiceTest, CroppedAndMovedMarkedCopyIsTracedToItsAssetWithOneClaim) {
  ASSERT_EQ(assets_.size(), static_cast<size_t>(kAssets));
  for (const EmbedOutcome& a : assets_) {
    EXPECT_TRUE(SignatureRow(f_.escrow(), a.asset.asset.id).has_value()) << "stored at Embed";
  }
  const int source = 2;
  const std::string suspect = CroppedAndMovedPly(assets_[source].marked_bytes, 0.6, 11);
  const int64_t claims_before = Count(f_.escrow(), "claims");
  const int64_t audit_before = Count(f_.escrow(), "audit_log");

  const auto start = std::chrono::steady_clock::now();
  auto got = Identify(suspect);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  std::cout << "[ measure  ] Identify among " << kAssets << " assets of " << kPoints
            << " points (suspect " << suspect.size() << " bytes): " << seconds
            << " s, of which ranking " << got->rank_stats.seconds << " s\n";

  EXPECT_TRUE(got->present) << Joined(got->notes);
  EXPECT_EQ(got->assets_considered, kAssets);
  EXPECT_TRUE(got->notes.empty()) << Joined(got->notes);
  ASSERT_FALSE(got->candidates.empty());
  const IdentifiedCandidate& best = got->candidates.front();
  EXPECT_EQ(best.asset_id, Id(source));
  EXPECT_EQ(best.name, "blob-2.ply");
  EXPECT_TRUE(best.tested);
  EXPECT_TRUE(best.present);
  EXPECT_LE(best.p_value, 1e-6);
  EXPECT_GE(best.p_value, best.p_value_uncorrected);  // corrected for 5 assets
  // Corrected for two tests (the ranking's pose, then the full search) per asset.
  EXPECT_NEAR(best.log10_p_value, std::log10(2 * kAssets) + best.report.log10_p_value, 1e-6);
  for (size_t i = 1; i < got->candidates.size(); ++i) {
    const IdentifiedCandidate& other = got->candidates[i];
    EXPECT_NE(other.asset_id, Id(source));
    EXPECT_FALSE(other.present) << other.asset_id << " p " << other.p_value;
    // Tested, unless the ranking found no pose for it and the source is present.
    if (!other.tested) {
      EXPECT_NE(other.note.find("is present and the shape ranking found no pose"),
                std::string::npos)
          << other.note;
    }
  }

  // Exactly one claim, for the best candidate, holding the whole report.
  EXPECT_EQ(Count(f_.escrow(), "claims"), claims_before + 1);
  EXPECT_EQ(Count(f_.escrow(), "audit_log"), audit_before + 1);
  auto claim = claims_.Get(f_.Call(Role::kLegal), got->claim_id);
  ASSERT_TRUE(claim.ok()) << claim.status().ToString();
  EXPECT_EQ(claim->asset_id, Id(source));
  EXPECT_EQ(claim->decision, storage::Decision::kPresent);
  EXPECT_EQ(claim->suspect_sha256, got->suspect_sha256);
  EXPECT_DOUBLE_EQ(claim->p_value, best.p_value);
  nlohmann::json report = nlohmann::json::parse(claim->report_json);
  EXPECT_EQ(report["kind"], "identify");
  EXPECT_EQ(report["decision"], "present");
  EXPECT_EQ(report["suspect_name"], "suspect.ply");
  EXPECT_EQ(report["assets_considered"], kAssets);
  ASSERT_EQ(report["candidates"].size(), got->candidates.size());
  EXPECT_EQ(report["candidates"][0]["asset_id"], Id(source));
  EXPECT_EQ(report["candidates"][0]["decision"], "present");
  EXPECT_TRUE(report["candidates"][0]["verify_report"].contains("patches"));
}

// The unmarked original ranks first by shape (the ranking knows no key), and
// the watermark test says absent: one absent claim.
TEST_F(IdentifyServiceTest, UnmarkedOriginalRanksFirstButIsAbsent) {
  const int64_t claims_before = Count(f_.escrow(), "claims");
  auto got = Identify(CroppedAndMovedPly(BumpyBlobPly(kPoints, 101), 0.7, 5), 2);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_FALSE(got->present);
  ASSERT_FALSE(got->candidates.empty());
  EXPECT_LE(got->candidates.size(), 2u);  // top_k
  EXPECT_EQ(got->candidates.front().asset_id, Id(1));
  EXPECT_EQ(got->candidates.front().rank, 1);
  for (const IdentifiedCandidate& c : got->candidates) EXPECT_FALSE(c.present) << c.asset_id;
  EXPECT_EQ(Count(f_.escrow(), "claims"), claims_before + 1);
  auto claim = claims_.Get(f_.Call(Role::kLegal), got->claim_id);
  ASSERT_TRUE(claim.ok()) << claim.status().ToString();
  EXPECT_EQ(claim->decision, storage::Decision::kAbsent);
  EXPECT_EQ(claim->asset_id, got->candidates.front().asset_id);
}

// A cloud that was never escrowed: absent; a claim only if some candidate
// was tested (a claim names an asset), the audit entry in any case.
// Nothing is present after the pose tests, so the 2 best ranked get the
// full registration search and the others keep their pose test (or, without
// a pose, stay untested), each with a note that says so.
TEST_F(IdentifyServiceTest, UnrelatedCloudIsAbsent) {
  const int64_t claims_before = Count(f_.escrow(), "claims");
  const int64_t audit_before = Count(f_.escrow(), "audit_log");
  auto got = Identify(CroppedAndMovedPly(BumpyBlobPly(kPoints, 999), 0.8, 3), 4);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_FALSE(got->present);
  for (const IdentifiedCandidate& c : got->candidates) {
    EXPECT_FALSE(c.present) << c.asset_id << " p " << c.p_value;
    if (c.rank <= 2) {
      EXPECT_TRUE(c.tested) << c.asset_id << ": " << c.note;
      EXPECT_NE(c.report.registration, "hint+icp") << "rank " << c.rank << " had the full search";
      EXPECT_EQ(c.note, "");
    } else if (c.tested) {
      EXPECT_EQ(c.report.registration, "hint+icp") << "rank " << c.rank;
      EXPECT_EQ(c.note,
                "tested by the shape ranking's pose only: the full registration search is for "
                "the 2 best ranked");
    } else {
      EXPECT_FALSE(c.pose.has_value()) << "rank " << c.rank;
      EXPECT_EQ(c.note,
                "not tested: the shape ranking found no pose for this one and the full "
                "registration search is for the 2 best ranked");
    }
  }
  EXPECT_EQ(got->candidates.size(), 4u) << "five assets ranked, four asked for";
  EXPECT_EQ(Count(f_.escrow(), "claims"), claims_before + (got->candidates.empty() ? 0 : 1));
  EXPECT_EQ(got->claim_id.empty(), got->candidates.empty());
  EXPECT_EQ(Count(f_.escrow(), "audit_log"), audit_before + 1);
  if (got->candidates.empty()) {
    EXPECT_TRUE(AnyNoteHas(got->notes, "no escrowed asset resembles the suspect"))
        << Joined(got->notes);
  }
}

// Assets embedded before identify existed have no signature row; one whose
// blob is damaged is the same. The first Identify derives their signatures
// from the originals, says so, and records the rows with its claim; the next
// service (a restarted server) reads them without a note.
TEST_F(IdentifyServiceTest, LegacyAndDamagedSignaturesAreDerivedNotedAndRecorded) {
  const std::string legacy = Id(0);
  const std::string damaged = Id(3);
  const std::optional<std::string> embedded = SignatureRow(f_.escrow(), legacy);
  ASSERT_TRUE(embedded.has_value());
  ASSERT_TRUE(f_.escrow()
                  ->WithTransaction([&](storage::Tx& tx) -> Status {
                    PM_RETURN_IF_ERROR(tx.db().Exec(
                        "DELETE FROM asset_derived WHERE kind = 'identify_signature' AND "
                        "asset_id = '" +
                        legacy + "'"));
                    return tx.audit().Append({"test", "Forget", legacy, "OK"}).status();
                  })
                  .ok());
  const std::optional<std::string> damaged_hash = SignatureRow(f_.escrow(), damaged);
  ASSERT_TRUE(damaged_hash.has_value());
  const std::string path = f_.escrow()->blobs().PathFor(*damaged_hash);
  std::filesystem::permissions(path, std::filesystem::perms::owner_write,
                               std::filesystem::perm_options::add);
  { std::ofstream(path, std::ios::binary | std::ios::trunc) << "not a signature"; }

  const int64_t claims_before = Count(f_.escrow(), "claims");
  auto got = Identify(CroppedAndMovedPly(assets_[0].marked_bytes, 0.7, 21), 2);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->assets_considered, kAssets) << "none skipped";
  EXPECT_TRUE(AnyNoteHas(
      got->notes, "identify signature of asset " + legacy + " missing, derived from the original"))
      << Joined(got->notes);
  EXPECT_TRUE(AnyNoteHas(got->notes, "identify signature of asset " + damaged +
                                         " unreadable, derived from the original"))
      << Joined(got->notes);
  EXPECT_TRUE(got->present) << Joined(got->notes);
  ASSERT_FALSE(got->candidates.empty());
  EXPECT_EQ(got->candidates.front().asset_id, legacy);
  EXPECT_EQ(Count(f_.escrow(), "claims"), claims_before + 1);

  // Recorded with the call: the same signature as Embed's, so the same blob.
  const std::optional<std::string> derived = SignatureRow(f_.escrow(), legacy);
  ASSERT_TRUE(derived.has_value());
  EXPECT_EQ(*derived, *embedded);
  EXPECT_TRUE(SignatureRow(f_.escrow(), damaged).has_value());

  // The index is current: no second derivation in this service...
  auto again = Identify(CroppedAndMovedPly(assets_[0].marked_bytes, 0.7, 22), 1);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_FALSE(AnyNoteHas(again->notes, "derived from the original")) << Joined(again->notes);
  // ... nor in a new one, which reads the recorded rows.
  identify_ = MakeIdentify(f_.escrow(), &limiter_, &verify_);
  auto fresh = Identify(CroppedAndMovedPly(assets_[0].marked_bytes, 0.7, 23), 1);
  ASSERT_TRUE(fresh.ok()) << fresh.status().ToString();
  EXPECT_FALSE(AnyNoteHas(fresh->notes, "derived from the original")) << Joined(fresh->notes);
  EXPECT_EQ(fresh->assets_considered, kAssets);
}

// Assets embedded after the first call are found by the next one.
TEST_F(IdentifyServiceTest, AssetsEmbeddedLaterAreIndexedByTheNextCall) {
  auto first = Identify(CroppedAndMovedPly(assets_[4].marked_bytes, 0.7, 31), 1);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  EXPECT_EQ(first->assets_considered, kAssets);
  EmbedRequestData r;
  r.name = "late.ply";
  r.params = SmallParams();
  auto late = embed_.Embed(f_.Call(Role::kAdmin), r, BumpyBlobPly(kPoints, 777));
  ASSERT_TRUE(late.ok()) << late.status().ToString();
  auto got = Identify(CroppedAndMovedPly(late->marked_bytes, 0.7, 32), 1);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->assets_considered, kAssets + 1);
  EXPECT_EQ(identify_->indexed(), static_cast<size_t>(kAssets + 1));
  ASSERT_EQ(got->candidates.size(), 1u);
  EXPECT_EQ(got->candidates.front().asset_id, late->asset.asset.id);
  EXPECT_TRUE(got->present) << Joined(got->notes);
}

// Two calls at once (the index is shared; its first update happens under
// contention) agree.
TEST_F(IdentifyServiceTest, ConcurrentCallsAgree) {
  const std::string suspect = CroppedAndMovedPly(assets_[3].marked_bytes, 0.7, 41);
  std::optional<Result<IdentifyOutcome>> a, b;
  std::thread other([&] { b.emplace(Identify(suspect, 1)); });
  a.emplace(Identify(suspect, 1));
  other.join();
  ASSERT_TRUE(a->ok()) << a->status().ToString();
  ASSERT_TRUE(b->ok()) << b->status().ToString();
  EXPECT_TRUE((*a)->present);
  EXPECT_TRUE((*b)->present);
  EXPECT_EQ((*a)->candidates.front().asset_id, Id(3));
  EXPECT_EQ((*b)->candidates.front().asset_id, Id(3));
  EXPECT_NE((*a)->claim_id, (*b)->claim_id);
  EXPECT_EQ((*a)->assets_considered, kAssets);
  EXPECT_EQ((*b)->assets_considered, kAssets);
}

// A candidate that cannot be tested (its key version is disabled) is reported
// untested and absent with a note; the call still answers.
TEST_F(IdentifyServiceTest, UntestableCandidateIsNotedNotFatal) {
  KeyAdmin keys(f_.escrow());
  CallContext admin = f_.Call(Role::kAdmin);
  ASSERT_TRUE(keys.Rotate(admin, "default").ok());
  ASSERT_TRUE(keys.SetEnabled(admin, "default", 1, false).ok());
  auto got = Identify(assets_[1].marked_bytes, 1);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_FALSE(got->present);
  ASSERT_EQ(got->candidates.size(), 1u);
  const IdentifiedCandidate& c = got->candidates.front();
  EXPECT_EQ(c.asset_id, Id(1));
  EXPECT_FALSE(c.tested);
  EXPECT_FALSE(c.present);
  EXPECT_NE(c.note.find("FAILED_PRECONDITION"), std::string::npos) << c.note;
  EXPECT_TRUE(AnyNoteHas(got->notes, Id(1))) << Joined(got->notes);
  EXPECT_FALSE(got->claim_id.empty());
}

TEST_F(IdentifyServiceTest, BadRequestsAreRefusedWithoutAClaim) {
  const int64_t claims_before = Count(f_.escrow(), "claims");
  const std::string& marked = assets_[0].marked_bytes;
  for (int top_k : {0, 21, -1}) {
    EXPECT_EQ(Identify(marked, top_k).status().code(), StatusCode::kInvalidArgument) << top_k;
  }
  IdentifyRequestData r;
  for (double p : {0.0, 1.0, 1.5, std::nan("")}) {
    r.p_threshold = p;
    EXPECT_EQ(identify_->Identify(f_.Call(Role::kLegal), r, marked).status().code(),
              StatusCode::kInvalidArgument)
        << p;
  }
  EXPECT_EQ(Identify("this is not a point cloud").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(Identify(marked.substr(0, 500)).status().code(), StatusCode::kInvalidArgument);
  r = IdentifyRequestData{};
  r.format = "obj";
  EXPECT_EQ(identify_->Identify(f_.Call(Role::kLegal), r, marked).status().code(),
            StatusCode::kInvalidArgument);
  ServiceOptions small = Options();
  small.max_points = 1000;
  auto limited = MakeIdentify(f_.escrow(), &limiter_, &verify_, small);
  Status too_many = limited->Identify(f_.Call(Role::kLegal), {}, marked).status();
  EXPECT_EQ(too_many.code(), StatusCode::kResourceExhausted) << too_many.ToString();
  EXPECT_EQ(Count(f_.escrow(), "claims"), claims_before);
}

// An escrow of its own: nothing embedded; then an asset that cannot be
// indexed (no signature row and an unreadable original: Embed refuses clouds
// too degenerate to describe, so this is how one arises); then a flat suspect.
TEST(IdentifyServiceEdgeTest, EmptyIndexUnindexableAssetAndFlatSuspectAreAbsentWithTheReason) {
  EscrowFixture f;
  WorkLimiter limiter(2);
  EmbedService embed(f.escrow(), &limiter, Options());
  VerifyService verify(f.escrow(), &limiter, Options());
  auto identify = MakeIdentify(f.escrow(), &limiter, &verify);
  IdentifyRequestData r;
  r.name = "suspect.ply";
  const std::string blob = BumpyBlobPly(3000, 5);

  const int64_t audit_before = Count(f.escrow(), "audit_log");
  auto empty = identify->Identify(f.Call(Role::kAdmin), r, blob);
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_FALSE(empty->present);
  EXPECT_TRUE(empty->candidates.empty());
  EXPECT_TRUE(empty->claim_id.empty());
  EXPECT_EQ(empty->assets_considered, 0);
  EXPECT_TRUE(AnyNoteHas(empty->notes, "no escrowed asset resembles the suspect"))
      << Joined(empty->notes);
  EXPECT_GT(empty->time_us, 0);
  EXPECT_EQ(Count(f.escrow(), "claims"), 0);
  EXPECT_EQ(Count(f.escrow(), "audit_log"), audit_before + 1) << "audited without a claim";

  // A flat square cannot be escrowed at all (nothing to register it by).
  PointCloud flat = testing::SmoothSurface(3000);
  flat.positions.col(2).setZero();
  Result<std::string> flat_ply = SerializeNewCloud(flat, CloudFormat::kPly);
  ASSERT_TRUE(flat_ply.ok());
  EmbedRequestData e;
  e.name = "flat.ply";
  e.params = SmallParams();
  EXPECT_EQ(embed.Embed(f.Call(Role::kPipeline), e, *flat_ply).status().code(),
            StatusCode::kFailedPrecondition);

  // An asset whose signature must be derived from an original that is gone.
  e.name = "lost.ply";
  auto lost = embed.Embed(f.Call(Role::kPipeline), e, BumpyBlobPly(3000, 6));
  ASSERT_TRUE(lost.ok()) << lost.status().ToString();
  const std::string lost_id = lost->asset.asset.id;
  ASSERT_TRUE(f.escrow()
                  ->WithTransaction([&](storage::Tx& tx) -> Status {
                    PM_RETURN_IF_ERROR(tx.db().Exec("DELETE FROM asset_derived WHERE asset_id = '" +
                                                    lost_id + "'"));
                    return tx.audit().Append({"test", "Forget", lost_id, "OK"}).status();
                  })
                  .ok());
  const std::string original = f.escrow()->blobs().PathFor(lost->asset.asset.original_blob);
  std::filesystem::permissions(original, std::filesystem::perms::owner_write,
                               std::filesystem::perm_options::add);
  { std::ofstream(original, std::ios::binary | std::ios::trunc) << "gone"; }
  for (int call = 0; call < 2; ++call) {  // named in every call, not only the first
    auto got = identify->Identify(f.Call(Role::kLegal), r, blob);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_FALSE(got->present);
    EXPECT_EQ(got->assets_considered, 0);
    EXPECT_TRUE(
        AnyNoteHas(got->notes, "asset " + lost_id + " (lost.ply) is not indexed: DATA_LOSS"))
        << Joined(got->notes);
  }

  // A flat suspect cannot be compared by shape: absent, and the note says why.
  auto flat_suspect = identify->Identify(f.Call(Role::kLegal), r, *flat_ply);
  ASSERT_TRUE(flat_suspect.ok()) << flat_suspect.status().ToString();
  EXPECT_FALSE(flat_suspect->present);
  EXPECT_TRUE(flat_suspect->candidates.empty());
  EXPECT_TRUE(AnyNoteHas(flat_suspect->notes, "coplanar")) << Joined(flat_suspect->notes);
}

TEST(IdentifyServiceRolesTest, LegalAndAdminMayIdentifyPipelineMayNot) {
  EXPECT_TRUE(CheckRole(Role::kLegal, Rpc::kIdentify).ok());
  EXPECT_TRUE(CheckRole(Role::kAdmin, Rpc::kIdentify).ok());
  Status refused = CheckRole(Role::kPipeline, Rpc::kIdentify);
  EXPECT_EQ(refused.code(), StatusCode::kPermissionDenied);
  EXPECT_NE(refused.message().find("Identify"), std::string::npos) << refused.message();
}

}  // namespace
}  // namespace pointmark::server
