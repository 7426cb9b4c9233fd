// TraceService on a real escrow and the real method, without gRPC: whose
// copy leaked, colluders included, and no innocent copy accused.
#include "server/trace_service.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "core/io/cloud_io.h"
#include "server/embed_service.h"
#include "server_test_util.h"

namespace pointmark::server {
namespace {

using storage::Role;
using testing::EscrowFixture;
using testing::SmallParams;
using testing::SmoothSurfacePly;

ServiceOptions Options() {
  ServiceOptions o;
  o.core_threads = 2;
  return o;
}

class TraceServiceTest : public ::testing::Test {
 protected:
  TraceServiceTest()
      : limiter_(2),
        embed_(f_.escrow(), &limiter_, Options()),
        verify_(f_.escrow(), &limiter_, Options()),
        trace_(f_.escrow(), &limiter_, &verify_, Options()) {}

  // One copy of the 4,000-point surface per recipient.
  void EmbedCopies(const std::vector<std::string>& recipients) {
    for (const std::string& recipient : recipients) {
      EmbedRequestData r;
      r.name = "surface.ply";
      r.recipient = recipient;
      r.params = SmallParams();
      auto out = embed_.Embed(f_.Call(Role::kPipeline), r, original_);
      ASSERT_TRUE(out.ok()) << out.status().ToString();
      copies_.push_back(std::move(out).value());
    }
  }
  PointCloud Cloud(const std::string& bytes) {
    auto file = CloudFile::Parse(bytes, CloudFormat::kPly);
    EXPECT_TRUE(file.ok()) << file.status().ToString();
    return file.ok() ? file->cloud() : PointCloud{};
  }
  std::string Bytes(const PointCloud& cloud) {
    auto bytes = SerializeNewCloud(cloud, CloudFormat::kPly);
    EXPECT_TRUE(bytes.ok());
    return bytes.ok() ? *bytes : std::string();
  }
  Result<TraceOutcome> Trace(const std::string& asset_id, std::string bytes) {
    VerifyRequestData r;
    r.asset_id = asset_id;
    r.name = "leak.ply";
    r.registration = RegistrationMode::kNone;
    return trace_.Trace(f_.Call(Role::kLegal), r, std::move(bytes));
  }
  // "recipient p=... " for each copy, for failure messages.
  static std::string Describe(const TraceOutcome& t) {
    std::string out;
    for (const TracedCopy& c : t.copies) {
      out += c.recipient + " log10p=" + std::to_string(c.log10_p_value) + "; ";
    }
    return out;
  }
  // The recipients reported present, in report order.
  static std::vector<std::string> Present(const TraceOutcome& t) {
    std::vector<std::string> out;
    for (const TracedCopy& c : t.copies) {
      if (c.present) out.push_back(c.recipient);
    }
    return out;
  }

  const std::string original_ = SmoothSurfacePly(4000, 11);
  EscrowFixture f_;
  WorkLimiter limiter_;
  EmbedService embed_;
  VerifyService verify_;
  TraceService trace_;
  std::vector<EmbedOutcome> copies_;
};

TEST_F(TraceServiceTest, FindsTheLeakersCopyWhicheverCopyIsNamed) {
  EmbedCopies({"alice", "bob", "carol", "dave"});
  for (const EmbedOutcome& named : copies_) {
    auto t = Trace(named.asset.asset.id, copies_[1].marked_bytes);
    ASSERT_TRUE(t.ok()) << t.status().ToString();
    EXPECT_TRUE(t->present);
    EXPECT_EQ(t->copies_tested, 4);
    EXPECT_EQ(t->source, copies_[0].asset.asset.original_blob);
    ASSERT_EQ(t->copies.size(), 4u);
    EXPECT_EQ(t->copies.front().asset_id, copies_[1].asset.asset.id);
    EXPECT_EQ(Present(*t), std::vector<std::string>{"bob"});
    // Corrected for 4 copies: never below the uncorrected p-value.
    for (const TracedCopy& c : t->copies) EXPECT_GE(c.p_value, c.p_value_uncorrected);
    EXPECT_FALSE(t->claim_id.empty());
  }
  // The claim names the leaker's copy; its JSON lists every copy.
  auto t = Trace(copies_[0].asset.asset.id, copies_[1].marked_bytes);
  ASSERT_TRUE(t.ok());
  nlohmann::json doc = nlohmann::json::parse(t->report_json);
  EXPECT_EQ(doc["kind"], "trace");
  EXPECT_EQ(doc["copies"].size(), 4u);
  EXPECT_EQ(doc["copies"][0]["recipient"], "bob");
  int64_t claims = 0;
  std::string claim_asset;
  ASSERT_TRUE(f_.escrow()
                  ->WithReadTransaction([&](storage::Tx& tx) -> Status {
                    PM_ASSIGN_OR_RETURN(claims, tx.db().QueryInt64("SELECT COUNT(*) FROM claims"));
                    PM_ASSIGN_OR_RETURN(storage::Claim c, tx.claims().Get(t->claim_id));
                    claim_asset = c.asset_id;
                    return Status::Ok();
                  })
                  .ok());
  EXPECT_EQ(claims, 5);  // one claim per trace
  EXPECT_EQ(claim_asset, copies_[1].asset.asset.id);
}

TEST_F(TraceServiceTest, AveragedAndStitchedCopiesFindEveryColluderAndNoInnocent) {
  EmbedCopies({"alice", "bob", "carol", "dave", "erin"});
  const PointCloud a = Cloud(copies_[0].marked_bytes);
  const PointCloud b = Cloud(copies_[1].marked_bytes);
  const PointCloud c = Cloud(copies_[2].marked_bytes);
  PointCloud averaged = a;
  averaged.positions = (a.positions + b.positions + c.positions) / 3.0;
  auto t = Trace(copies_[4].asset.asset.id, Bytes(averaged));
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  std::vector<std::string> found = Present(*t);
  std::sort(found.begin(), found.end());
  EXPECT_EQ(found, (std::vector<std::string>{"alice", "bob", "carol"})) << Describe(*t);

  // Stitched: alice's copy below the median x, dave's above (the same points).
  const PointCloud d = Cloud(copies_[3].marked_bytes);
  const Eigen::VectorXd x = Cloud(original_).positions.col(0);
  std::vector<double> sorted(x.data(), x.data() + x.size());
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  PointCloud stitched = a;
  for (int64_t i = 0; i < stitched.size(); ++i) {
    if (x(i) >= median) stitched.positions.row(i) = d.positions.row(i);
  }
  t = Trace(copies_[0].asset.asset.id, Bytes(stitched));
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  found = Present(*t);
  std::sort(found.begin(), found.end());
  EXPECT_EQ(found, (std::vector<std::string>{"alice", "dave"})) << Describe(*t);
}

TEST_F(TraceServiceTest, TheUnmarkedOriginalAccusesNobody) {
  EmbedCopies({"alice", "bob"});
  auto t = Trace(copies_[0].asset.asset.id, original_);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_FALSE(t->present);
  EXPECT_TRUE(Present(*t).empty());
  EXPECT_EQ(t->copies_tested, 2);
  EXPECT_FALSE(t->claim_id.empty());  // an absent result is evidence too
}

TEST_F(TraceServiceTest, OneCopyAndOtherPatchingAndUnknownAssets) {
  EmbedCopies({"alice"});
  auto t = Trace(copies_[0].asset.asset.id, copies_[0].marked_bytes);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_TRUE(t->present);
  ASSERT_FALSE(t->notes.empty());
  EXPECT_NE(t->notes.back().find("one copy"), std::string::npos) << t->notes.back();

  // A copy of the same original with other patching parameters is listed
  // untested, and not counted in the correction.
  EmbedRequestData other;
  other.name = "surface.ply";
  other.recipient = "zed";
  other.params = SmallParams();
  other.params.bits = 12;
  ASSERT_TRUE(embed_.Embed(f_.Call(Role::kPipeline), other, original_).ok());
  t = Trace(copies_[0].asset.asset.id, copies_[0].marked_bytes);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->copies_tested, 1);
  ASSERT_EQ(t->copies.size(), 2u);
  EXPECT_FALSE(t->copies.back().tested);
  EXPECT_EQ(t->copies.back().recipient, "zed");
  EXPECT_NE(t->copies.back().note.find("other patching"), std::string::npos);

  EXPECT_EQ(Trace("ast_0000000000000000", copies_[0].marked_bytes).status().code(),
            StatusCode::kNotFound);
}

}  // namespace
}  // namespace pointmark::server
