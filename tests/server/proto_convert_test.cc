// The conversions between wire messages and the service classes' types that
// the handlers use (server/proto_convert.h), without a server.
#include "server/proto_convert.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace pointmark::server {
namespace {

TEST(ProtoConvertTest, UnsetParamsTakeCoreDefaults) {
  auto p = ParamsFromProto(pb::WatermarkParams());
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  const WatermarkParams defaults;
  EXPECT_EQ(p->bits, defaults.bits);
  EXPECT_EQ(p->patch_size, 0);
  EXPECT_DOUBLE_EQ(p->color_strength, defaults.color_strength);
  EXPECT_TRUE(p->skip_null_space);
  EXPECT_EQ(p->prng, PrngMode::kKeyed);
}

TEST(ProtoConvertTest, ColorStrengthAndSkipNullSpaceAreAccepted) {
  pb::WatermarkParams in;
  in.set_color_strength(0.02);
  in.set_skip_null_space(false);
  auto p = ParamsFromProto(in);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_DOUBLE_EQ(p->color_strength, 0.02);
  EXPECT_FALSE(p->skip_null_space);
  in.set_skip_null_space(true);
  p = ParamsFromProto(in);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_TRUE(p->skip_null_space);
}

TEST(ProtoConvertTest, ParamsOutOfRangeAreInvalidArgument) {
  pb::WatermarkParams in;
  in.set_color_strength(0.9);  // WatermarkParams::Validate: at most 0.5
  EXPECT_EQ(ParamsFromProto(in).status().code(), StatusCode::kInvalidArgument);
  in.set_color_strength(NAN);
  EXPECT_EQ(ParamsFromProto(in).status().code(), StatusCode::kInvalidArgument);
  pb::WatermarkParams bits;
  bits.set_bits(2'000'000);
  auto refused = ParamsFromProto(bits);
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("params.bits"), std::string::npos);
}

TEST(ProtoConvertTest, ParamsRoundTripThroughTheProto) {
  WatermarkParams p;
  p.bits = 20;
  p.patch_size = 900;
  p.prng = PrngMode::kPaper;
  p.colors = true;
  p.color_strength = 0.03;
  p.skip_null_space = false;
  pb::WatermarkParams proto;
  ParamsToProto(p, &proto);
  EXPECT_TRUE(proto.has_skip_null_space());
  auto back = ParamsFromProto(proto);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->bits, 20);
  EXPECT_EQ(back->patch_size, 900);
  EXPECT_EQ(back->prng, PrngMode::kPaper);
  EXPECT_TRUE(back->colors);
  EXPECT_DOUBLE_EQ(back->color_strength, 0.03);
  EXPECT_FALSE(back->skip_null_space);
}

TEST(ProtoConvertTest, VerifyReportCarriesTheRegistration) {
  VerifyOutcome outcome;
  outcome.report.registration_linear << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  outcome.report.registration_translation << 10, 11, 12;
  outcome.report.colors_checked = true;
  pb::VerifyReport out;
  VerifyReportToProto(outcome, &out);
  ASSERT_EQ(out.registration_linear_size(), 9);
  EXPECT_EQ(out.registration_linear(1), 2);  // row-major: (0, 1)
  EXPECT_EQ(out.registration_linear(3), 4);  // (1, 0)
  ASSERT_EQ(out.registration_translation_size(), 3);
  EXPECT_EQ(out.registration_translation(2), 12);
  EXPECT_TRUE(out.colors_checked());
}

// Issue 14, finding 8: names and recipients had no length limit, yet they are
// stored with the asset and echoed into claims and audit entries.
TEST(ProtoConvertTest, RegressionLongNamesAndRecipientsAreRefused) {
  pb::EmbedHeader embed;
  embed.set_name(std::string(kMaxNameBytes, 'n'));
  embed.set_recipient(std::string(256, 'r'));
  EXPECT_TRUE(EmbedHeaderFromProto(embed).ok());
  embed.set_recipient(std::string(257, 'r'));
  Status s = EmbedHeaderFromProto(embed).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "header.recipient must be at most 256 bytes, got 257");
  // Issue 12: a recipient is printed in trace reports; no control characters.
  embed.set_recipient("alice\nrecipient: bob");
  s = EmbedHeaderFromProto(embed).status();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "header.recipient has a control character (byte 10) at offset 5");
  embed.set_recipient("Zoë Müller, ACME GmbH");  // UTF-8 is fine
  EXPECT_TRUE(EmbedHeaderFromProto(embed).ok());
  embed.set_recipient("");
  embed.set_name(std::string(kMaxNameBytes + 1, 'n'));
  EXPECT_EQ(EmbedHeaderFromProto(embed).status().code(), StatusCode::kInvalidArgument);

  pb::VerifyHeader verify;
  verify.set_asset_id("ast_0");
  verify.set_name(std::string(kMaxNameBytes + 1, 'n'));
  s = VerifyHeaderFromProto(verify).status();
  EXPECT_NE(s.message().find("header.name must be at most 1024 bytes"), std::string::npos)
      << s.ToString();
  pb::IdentifyHeader identify;
  identify.set_name(std::string(kMaxNameBytes + 1, 'n'));
  EXPECT_EQ(IdentifyHeaderFromProto(identify).status().code(), StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, IdentifyHeaderDefaultsAndLimits) {
  pb::IdentifyHeader h;
  h.set_name("leak.ply");
  auto d = IdentifyHeaderFromProto(h);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(d->top_k, 5);
  EXPECT_EQ(d->p_threshold, 1e-6);
  EXPECT_EQ(d->name, "leak.ply");
  h.set_top_k(20);
  h.set_p_threshold(1e-9);
  d = IdentifyHeaderFromProto(h);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(d->top_k, 20);
  EXPECT_EQ(d->p_threshold, 1e-9);
  h.set_top_k(21);
  EXPECT_EQ(IdentifyHeaderFromProto(h).status().code(), StatusCode::kInvalidArgument);
  h.set_top_k(1);
  h.set_p_threshold(1);
  EXPECT_EQ(IdentifyHeaderFromProto(h).status().code(), StatusCode::kInvalidArgument);
  h.set_p_threshold(0);
  h.set_format("obj");
  EXPECT_EQ(IdentifyHeaderFromProto(h).status().code(), StatusCode::kInvalidArgument);
}

TEST(ProtoConvertTest, IdentifyReportKeepsTheOrderAndTheClaim) {
  IdentifyOutcome o;
  o.claim_id = "clm_1";
  o.assets_considered = 7;
  o.time_us = 1'700'000'000'000'000;
  IdentifiedCandidate c;
  c.asset_id = "ast_b";
  c.present = true;
  c.p_value = 0;
  c.log10_p_value = -400;
  c.report.registration = "global+icp";
  o.candidates = {c, IdentifiedCandidate{}};
  o.present = true;
  pb::IdentifyReport p;
  IdentifyReportToProto(o, &p);
  EXPECT_EQ(p.decision(), "present");
  ASSERT_EQ(p.candidates_size(), 2);
  EXPECT_EQ(p.candidates(0).asset_id(), "ast_b");
  EXPECT_EQ(p.candidates(0).decision(), "present");
  EXPECT_EQ(p.candidates(0).log10_p_value(), -400);
  EXPECT_EQ(p.candidates(0).registration(), "global+icp");
  EXPECT_EQ(p.candidates(1).decision(), "absent");
  EXPECT_EQ(p.claim_id(), "clm_1");
  EXPECT_EQ(p.assets_considered(), 7u);
  EXPECT_EQ(p.time().seconds(), 1'700'000'000);
}

TEST(ProtoConvertTest, AuditVerificationAndGarbageCollection) {
  storage::AuditVerification v;
  v.ok = false;
  v.entries_checked = 41;
  v.first_bad_seq = 17;
  v.reason = "entry_hash mismatch";
  pb::VerifyAuditLogResponse audit;
  AuditVerificationToProto(v, &audit);
  EXPECT_FALSE(audit.ok());
  EXPECT_EQ(audit.entries(), 41u);
  EXPECT_EQ(audit.first_bad_seq(), 17u);
  EXPECT_EQ(audit.problem(), "entry_hash mismatch");

  GcOutcome gc;
  gc.report.removed = {"a", "b"};
  gc.report.removed_bytes = 5120;
  gc.report.removed_temp_files = 1;
  gc.report.kept_referenced = 14;
  gc.report.kept_young = 3;
  gc.grace_us = 86'400'999'999;  // whole seconds, rounded down
  pb::CollectGarbageResponse out;
  GcOutcomeToProto(gc, &out);
  EXPECT_EQ(out.removed_blobs(), 2u);
  EXPECT_EQ(out.removed_bytes(), 5120u);
  EXPECT_EQ(out.removed_temp_files(), 1u);
  EXPECT_EQ(out.kept_referenced(), 14u);
  EXPECT_EQ(out.kept_young(), 3u);
  EXPECT_EQ(out.grace_seconds(), 86'400u);
}

TEST(ProtoConvertTest, PagesAndTokens) {
  storage::Page<storage::Claim> claims;
  claims.items.resize(2);
  claims.items[0].id = "clm_1";
  claims.items[1].id = "clm_2";
  claims.next_page_token = "next";
  pb::ListClaimsResponse list;
  ClaimPageToProto(claims, &list);
  ASSERT_EQ(list.claims_size(), 2);
  EXPECT_EQ(list.claims(1).claim_id(), "clm_2");
  EXPECT_EQ(list.next_page_token(), "next");

  storage::NewToken token;
  token.info.id = "tok_1";
  token.info.role = storage::Role::kLegal;
  token.token = "secret";
  pb::CreateTokenResponse created;
  NewTokenToProto(token, &created);
  EXPECT_EQ(created.token().token_id(), "tok_1");
  EXPECT_EQ(created.token().role(), "legal");
  EXPECT_EQ(created.secret(), "secret");

  EXPECT_EQ(*PageSizeFromProto(500), 500);
  EXPECT_EQ(PageSizeFromProto(1'000'001).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::server
