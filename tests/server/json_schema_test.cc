// The project's one JSON schema (core/report_json.h) and the wire messages
// agree: every key core writes is a field of the proto message under the same
// name, and the proto the server sends carries the same value. The client
// prints proto messages as JSON under their field names, so this is what keeps
// `pointmark verify --json` and `pointmark-lab verify --json` alike.
#include <google/protobuf/descriptor.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "core/report_json.h"
#include "server/proto_convert.h"

namespace pointmark::server {
namespace {

using nlohmann::json;

// `message` as protobuf's JSON, under the proto field names, every field
// printed (defaults too), parsed.
json ProtoJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string text;
  auto status = google::protobuf::util::MessageToJsonString(message, &text, options);
  EXPECT_TRUE(status.ok()) << status.ToString();
  return json::parse(text);
}

// Each key of `core` names a field of `descriptor` (recursively for objects
// in arrays, e.g. patches), and `proto` holds the same value under it.
// Numbers compare as doubles (protobuf prints 64-bit integers as strings).
void ExpectSameValues(const json& core, const json& proto,
                      const google::protobuf::Descriptor* descriptor, const std::string& path) {
  ASSERT_TRUE(core.is_object()) << path;
  ASSERT_TRUE(proto.is_object()) << path;
  for (const auto& [key, value] : core.items()) {
    const std::string where = path + "." + key;
    const google::protobuf::FieldDescriptor* field = descriptor->FindFieldByName(key);
    ASSERT_NE(field, nullptr) << where << " is not a field of " << descriptor->full_name();
    ASSERT_TRUE(proto.contains(key)) << where << " is missing from the proto's JSON";
    const json& got = proto[key];
    if (value.is_array()) {
      ASSERT_TRUE(got.is_array()) << where;
      ASSERT_EQ(got.size(), value.size()) << where;
      for (size_t i = 0; i < value.size(); ++i) {
        const std::string item = where + "[" + std::to_string(i) + "]";
        if (value[i].is_object()) {
          ASSERT_NE(field->message_type(), nullptr) << item;
          ExpectSameValues(value[i], got[i], field->message_type(), item);
        } else if (value[i].is_number()) {
          ASSERT_TRUE(got[i].is_number()) << item << ": " << got[i].dump();
          EXPECT_DOUBLE_EQ(got[i].get<double>(), value[i].get<double>()) << item;
        } else {
          EXPECT_EQ(got[i], value[i]) << item;
        }
      }
    } else if (value.is_number()) {
      const double number = got.is_string()   ? std::stod(got.get<std::string>())
                            : got.is_number() ? got.get<double>()
                                              : NAN;
      EXPECT_DOUBLE_EQ(number, value.get<double>()) << where << ": " << got.dump();
    } else {
      EXPECT_EQ(got, value) << where;
    }
  }
}

// Non-default everywhere, so a value left unset in the proto shows.
VerifyReport SampleReport() {
  VerifyReport r;
  r.present = true;
  r.paper_rule_present = true;
  r.c_hat = 0.9375;
  r.c_pooled = 0.96875;
  r.p_value = 3.25e-9;
  r.log10_p_value = -8.488;
  r.p_value_bound = 4.5e-4;
  r.combined_z = 6.125;
  r.patches_tested = 2;
  r.registration = "pca+icp";
  r.registration_linear << 0.5, -0.25, 0.125, 0.75, 1.5, -0.0625, 0.03125, 0.875, 1.25;
  r.registration_translation << 0.1, -0.2, 0.3;
  r.registration_rms = 0.00125;
  r.registration_overlap = 0.375;
  r.registration_budget_exhausted = true;
  r.registration_note = "global registration: found no consistent sample";
  r.colors_checked = true;
  PatchReport a;
  a.points = 512;
  a.coverage = 0.96;
  a.correlation = 0.9375;
  a.erasures = 1;
  a.z_score = 4.75;
  a.p_value = 1e-6;
  PatchReport b;
  b.points = 640;
  b.coverage = 0.5;
  b.correlation = 0.8125;
  b.z_score = 2.5;
  b.p_value = 0.0062;
  PatchReport c;
  c.points = 700;
  c.coverage = 0;
  c.missing = true;
  r.patches = {a, b, c};
  return r;
}

WatermarkParams SampleParams() {
  WatermarkParams p;
  p.bits = 24;
  p.chip_rate = 4;
  p.freq_usage = 12;
  p.strength = 0.0025;
  p.patch_size = 1500;
  p.neighbors = 10;
  p.prng = PrngMode::kPaper;
  p.colors = true;
  p.color_strength = 0.01;
  p.skip_null_space = false;
  return p;
}

TEST(JsonSchemaTest, VerifyReportKeysAreProtoFieldsWithTheSameValues) {
  VerifyOutcome outcome;
  outcome.report = SampleReport();
  pb::VerifyReport proto;
  VerifyReportToProto(outcome, &proto);
  const json core = VerifyReportToJson(outcome.report);
  ASSERT_TRUE(core.contains("registration_linear"));  // the sample covers the whole schema
  ASSERT_EQ(core["patches"].size(), 3u);
  ExpectSameValues(core, ProtoJson(proto), pb::VerifyReport::descriptor(), "report");
}

TEST(JsonSchemaTest, ParamsKeysAreProtoFieldsWithTheSameValues) {
  pb::WatermarkParams proto;
  ParamsToProto(SampleParams(), &proto);
  ExpectSameValues(ParamsToJson(SampleParams()), ProtoJson(proto),
                   pb::WatermarkParams::descriptor(), "params");
}

TEST(JsonSchemaTest, DefaultParamsResolveThePatchSizeLikeTheJson) {
  WatermarkParams defaults;
  ASSERT_EQ(defaults.patch_size, 0);
  pb::WatermarkParams proto;
  ParamsToProto(defaults, &proto);
  EXPECT_EQ(proto.patch_size(), static_cast<uint32_t>(defaults.min_patch_points()));
  ExpectSameValues(ParamsToJson(defaults), ProtoJson(proto), pb::WatermarkParams::descriptor(),
                   "params");
}

TEST(JsonSchemaTest, DistortionKeysAreProtoFieldsWithTheSameValues) {
  Distortion d;
  d.rms = 0.0013;
  d.max = 0.0049;
  d.rms_fraction = 0.00098;
  d.max_fraction = 0.0037;
  d.color_rms = 0.85;
  pb::Distortion proto;
  DistortionToProto(d, &proto);
  ExpectSameValues(DistortionToJson(d), ProtoJson(proto), pb::Distortion::descriptor(),
                   "distortion");
}

// The identify report the claim records uses the wire names too; it adds only
// "kind", "suspect_name" and each candidate's "verify_report" (the Verify
// schema, tested above).
TEST(JsonSchemaTest, IdentifyReportKeysAreProtoFieldsWithTheSameValues) {
  IdentifyOutcome o;
  o.present = true;
  o.assets_considered = 1234;
  o.top_k = 3;
  o.p_threshold = 1e-7;
  o.budget_exhausted = true;
  o.rank_stats.budget_exhausted = true;
  o.suspect_sha256 = std::string(64, 'a');
  o.notes = {"identify signature of asset ast_1 missing, derived from the original"};
  IdentifiedCandidate a;
  a.asset_id = "ast_1";
  a.name = "statue.ply";
  a.rank = 2;
  a.rank_score = 87;
  a.tested = true;
  a.present = true;
  a.p_value = 4e-12;
  a.log10_p_value = -11.39794;
  a.p_value_uncorrected = 3.24e-15;
  a.report = SampleReport();
  IdentifiedCandidate b;
  b.asset_id = "ast_2";
  b.rank = 1;
  b.rank_score = 90;
  b.note = "not tested: FAILED_PRECONDITION: key version disabled";
  o.candidates = {a, b};
  pb::IdentifyReport proto;
  IdentifyReportToProto(o, &proto);
  json core = json::parse(IdentifyReportToJson(o, "suspect.ply"));
  EXPECT_EQ(core["kind"], "identify");
  EXPECT_EQ(core["suspect_name"], "suspect.ply");
  ASSERT_TRUE(core["candidates"][0].contains("verify_report"));
  EXPECT_FALSE(core["candidates"][1].contains("verify_report"));  // not tested
  core.erase("kind");
  core.erase("suspect_name");
  for (json& c : core["candidates"]) c.erase("verify_report");
  ExpectSameValues(core, ProtoJson(proto), pb::IdentifyReport::descriptor(), "identify");
}

// The trace report the claim records uses the wire names too; it adds only
// "kind", "suspect_name", "measured" and "eigen_cache_used".
TEST(JsonSchemaTest, TraceReportKeysAreProtoFieldsWithTheSameValues) {
  TraceOutcome o;
  o.present = true;
  o.source = std::string(64, 'b');
  o.asset_id = "ast_2";
  o.p_threshold = 1e-7;
  o.copies_tested = 2;
  o.suspect_sha256 = std::string(64, 'a');
  o.measured = SampleReport();
  o.notes = {"a note"};
  TracedCopy a;
  a.asset_id = "ast_1";
  a.name = "statue.ply";
  a.recipient = "alice";
  a.key_name = "default";
  a.key_version = 3;
  a.tested = true;
  a.present = true;
  a.p_value = 4e-12;
  a.log10_p_value = -11.39794;
  a.p_value_uncorrected = 2e-12;
  a.c_hat = 0.875;
  a.c_pooled = 1;
  TracedCopy b;
  b.asset_id = "ast_2";
  b.recipient = "bob";
  b.note = "not tested: made with other patching parameters";
  o.copies = {a, b};
  pb::TraceReport proto;
  TraceReportToProto(o, &proto);
  json core = json::parse(TraceReportToJson(o, "suspect.ply"));
  EXPECT_EQ(core["kind"], "trace");
  EXPECT_EQ(core["measured"]["registration"], "pca+icp");
  EXPECT_FALSE(core["measured"].contains("p_value"));  // no key, no decision
  for (const char* extra : {"kind", "suspect_name", "measured", "eigen_cache_used"}) {
    core.erase(extra);
  }
  ExpectSameValues(core, ProtoJson(proto), pb::TraceReport::descriptor(), "trace");
}

}  // namespace
}  // namespace pointmark::server
