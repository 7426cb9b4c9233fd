#include "storage/claim_store.h"

#include <gtest/gtest.h>

#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::FakeClock;
using testing::FakeHash;
using testing::TempDir;

class ClaimStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    escrow_ = testing::OpenEscrow(dir_.path(), clock_);
    PM_ASSERT_OK(escrow_->WithTransaction([&](Tx& tx) -> Status {
      PM_RETURN_IF_ERROR(tx.keys().Create("brand").status());
      for (int i = 0; i < 2; ++i) {
        NewAsset a;
        a.input_format = "ply";
        a.input_sha256 = FakeHash(i);
        a.original_blob = a.marked_blob = a.record_blob = FakeHash(10 + i);
        a.key_name = "brand";
        a.key_version = 1;
        PM_ASSIGN_OR_RETURN(CreateAssetResult c, tx.assets().Create(a));
        assets_.push_back(c.asset.id);
      }
      return tx.audit().Append({"test", "Setup", "", "OK"}).status();
    }));
  }

  Result<Claim> Record(const NewClaim& c) {
    Result<Claim> out = Internal("unset");
    Status s = escrow_->WithTransaction([&](Tx& tx) -> Status {
      out = tx.claims().Record(c);
      PM_RETURN_IF_ERROR(out.status());
      return tx.audit().Append({c.caller, "Verify", out->id, "OK"}).status();
    });
    if (!s.ok()) return s;
    return out;
  }

  std::vector<std::string> ListAll(ListClaimsOptions o) {
    std::vector<std::string> ids;
    do {
      Result<Page<Claim>> page = Internal("unset");
      Status s = escrow_->WithReadTransaction([&](Tx& tx) {
        page = tx.claims().List(o);
        return page.status();
      });
      EXPECT_TRUE(s.ok()) << s.ToString();
      if (!s.ok()) break;
      for (const Claim& c : page->items) ids.push_back(c.id);
      o.page_token = page->next_page_token;
    } while (!o.page_token.empty());
    return ids;
  }

  TempDir dir_;
  FakeClock clock_;
  std::unique_ptr<Escrow> escrow_;
  std::vector<std::string> assets_;
};

TEST_F(ClaimStoreTest, RecordAndGet) {
  NewClaim c;
  c.asset_id = assets_[0];
  c.caller = "tok_legal";
  c.suspect_sha256 = FakeHash(77);
  c.decision = Decision::kPresent;
  c.p_value = 1e-12;
  c.c_hat = 0.83;
  c.report_json = R"({"bits":64})";
  c.registration_method = "icp";
  Result<Claim> r = Record(c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->id.rfind("clm_", 0), 0u);
  PM_ASSERT_OK(escrow_->WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(Claim got, tx.claims().Get(r->id));
    EXPECT_EQ(got.asset_id, c.asset_id);
    EXPECT_EQ(got.caller, c.caller);
    EXPECT_EQ(got.suspect_sha256, c.suspect_sha256);
    EXPECT_EQ(got.decision, Decision::kPresent);
    EXPECT_EQ(got.p_value, c.p_value);
    EXPECT_EQ(got.c_hat, c.c_hat);
    EXPECT_EQ(got.report_json, c.report_json);
    EXPECT_EQ(got.registration_method, c.registration_method);
    EXPECT_EQ(got.created_at_us, r->created_at_us);
    EXPECT_EQ(tx.claims().Get("clm_nope").status().code(), StatusCode::kNotFound);
    return Status::Ok();
  }));
}

TEST_F(ClaimStoreTest, RejectsBadClaims) {
  NewClaim c;
  c.asset_id = assets_[0];
  c.suspect_sha256 = FakeHash(1);
  c.p_value = 1.5;
  EXPECT_EQ(Record(c).status().code(), StatusCode::kInvalidArgument);
  c.p_value = 0.5;
  c.asset_id = "ast_missing";
  EXPECT_EQ(Record(c).status().code(), StatusCode::kFailedPrecondition);
  c.asset_id = assets_[0];
  c.suspect_sha256 = "xyz";
  EXPECT_EQ(Record(c).status().code(), StatusCode::kInvalidArgument);
}

// 40 claims over two assets, both decisions, at known times; every filter
// combination and page size is compared with a brute-force filter.
TEST_F(ClaimStoreTest, FiltersAndPaginationMatchBruteForce) {
  const int64_t t0 = int64_t{1710000000} * 1000000;
  std::vector<Claim> all;
  for (int i = 0; i < 40; ++i) {
    clock_.Set(t0 + int64_t{i} * 1000);
    NewClaim c;
    c.asset_id = assets_[i % 2];
    c.caller = "tok_x";
    c.suspect_sha256 = FakeHash(i);
    c.decision = (i % 3 == 0) ? Decision::kPresent : Decision::kAbsent;
    c.p_value = 0.01 * (i % 10);
    Result<Claim> r = Record(c);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    all.push_back(*r);
  }
  const std::optional<std::string> assets[] = {std::nullopt, assets_[0], assets_[1]};
  const std::optional<Decision> decisions[] = {std::nullopt, Decision::kPresent, Decision::kAbsent};
  const std::pair<std::optional<int64_t>, std::optional<int64_t>> ranges[] = {
      {std::nullopt, std::nullopt},
      {t0 + 10000, std::nullopt},
      {std::nullopt, t0 + 25000},
      {t0 + 5000, t0 + 30500}};
  int combos = 0;
  for (const auto& asset : assets) {
    for (const auto& decision : decisions) {
      for (const auto& [from, to] : ranges) {
        std::vector<std::string> expected;
        for (const Claim& c : all) {
          if (asset && c.asset_id != *asset) continue;
          if (decision && c.decision != *decision) continue;
          if (from && c.created_at_us < *from) continue;
          if (to && c.created_at_us >= *to) continue;
          expected.push_back(c.id);
        }
        for (int page_size : {1, 4, 7, 50}) {
          ListClaimsOptions o;
          o.page_size = page_size;
          o.asset_id = asset;
          o.decision = decision;
          o.from_us = from;
          o.to_us = to;
          EXPECT_EQ(ListAll(o), expected) << "combo " << combos << " page " << page_size;
        }
        ++combos;
      }
    }
  }
  EXPECT_EQ(combos, 36);
}

}  // namespace
}  // namespace pointmark::storage
