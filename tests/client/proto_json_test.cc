#include "client/proto_json.h"

#include <sstream>

#include <gtest/gtest.h>

#include "pointmark/v1/admin.pb.h"
#include "pointmark/v1/watermark.pb.h"

namespace pointmark::client {
namespace {

namespace pb = ::pointmark::v1;

TEST(ProtoJsonTest, KeepsProtoNamesDefaultsAndExact64BitNumbers) {
  pb::EmbedResult r;
  r.set_asset_id("a1");
  r.set_points(uint64_t{1} << 53 | 1);  // not representable as a double
  const nlohmann::ordered_json j = ToJson(r);
  EXPECT_EQ(j["asset_id"], "a1");
  EXPECT_EQ(j["points"].get<uint64_t>(), (uint64_t{1} << 53) | 1);
  EXPECT_EQ(j["reused"], false);           // default still present
  EXPECT_TRUE(j["distortion"].is_null());  // unset message
  EXPECT_EQ(j.size(), static_cast<size_t>(pb::EmbedResult::descriptor()->field_count()));
}

TEST(ProtoJsonTest, OnlyTheSetOneofMemberAppears) {
  pb::EmbedResponse resp;
  resp.mutable_progress()->set_stage("eigen");
  const nlohmann::ordered_json j = ToJson(resp);
  EXPECT_TRUE(j.contains("progress"));
  EXPECT_FALSE(j.contains("result"));
  EXPECT_FALSE(j.contains("chunk"));
  EXPECT_EQ(j["progress"]["stage"], "eigen");
}

TEST(ProtoJsonTest, TimestampsRoundTripThroughRfc3339) {
  pb::Token t;
  t.mutable_created()->set_seconds(1714564800);  // 2024-05-01T12:00:00Z
  const nlohmann::ordered_json j = ToJson(t);
  EXPECT_EQ(j["created"], "2024-05-01T12:00:00Z");
  google::protobuf::Timestamp parsed;
  ASSERT_TRUE(ParseTimestamp(j["created"], &parsed));
  EXPECT_EQ(parsed.seconds(), 1714564800);
  ASSERT_TRUE(ParseTimestamp("2024-05-01", &parsed));
  EXPECT_EQ(parsed.seconds(), 1714564800 - 12 * 3600);
  EXPECT_FALSE(ParseTimestamp("yesterday", &parsed));
}

TEST(ProtoJsonTest, RepeatedFieldsBecomeArrays) {
  pb::VerifyReport r;
  r.add_notes("n1");
  r.add_notes("n2");
  r.add_patches()->set_index(4);
  const nlohmann::ordered_json j = ToJson(r);
  ASSERT_EQ(j["notes"].size(), 2u);
  EXPECT_EQ(j["notes"][1], "n2");
  EXPECT_EQ(j["patches"][0]["index"], 4);
}

TEST(ProtoJsonTest, TableAlignsColumnsAndMarksMissingValues) {
  nlohmann::ordered_json rows = {{{"id", "a"}, {"n", 1}}, {{"id", "longer"}}};
  std::ostringstream out;
  PrintTable(out, rows, {"id", "n"});
  EXPECT_EQ(out.str(), "ID      N\na       1\nlonger  -\n");
}

}  // namespace
}  // namespace pointmark::client
