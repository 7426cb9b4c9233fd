#include "lab/local_report.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "core/io/cloud_io.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/report_check.h"
#include "evidence/report_html.h"
#include "tests/core/test_clouds.h"

namespace pointmark::lab {
namespace {

// The lab's report of a local verify: the server's page, from the same
// payload format, unsigned and saying so; `claims check` never calls it
// authentic.
TEST(LocalReportTest, AnUnsignedReportOfALocalVerifyShowsItsDecisionAndViews) {
  const std::string dir = ::testing::TempDir() + "/local_report_test";
  std::filesystem::create_directories(dir);
  const PointCloud original = testing::WavySheet(4000, 2);
  auto embedded = Embed(original, "owner key", testing::SmallParams(), testing::FixedCopy());
  ASSERT_TRUE(embedded.ok()) << embedded.status().ToString();
  VerifyOptions options;
  options.registration = RegistrationMode::kNone;
  auto report = Verify(original, embedded->record, "owner key", embedded->marked, options);
  ASSERT_TRUE(report.ok());
  ASSERT_TRUE(report->present);
  const PointCloud& marked = embedded->marked;
  for (const auto& [name, cloud] :
       {std::pair{"original.xyz", &original}, std::pair{"suspect.xyz", &marked}}) {
    ASSERT_TRUE(
        WriteStringToFile(dir + "/" + name, *SerializeNewCloud(*cloud, CloudFormat::kXyz)).ok());
  }
  const std::string out = dir + "/report.html";
  const Status written = WriteLocalReport({.original_path = dir + "/original.xyz",
                                           .suspect_path = dir + "/suspect.xyz",
                                           .key_path = dir + "/owner.key",
                                           .original = &original,
                                           .suspect = &embedded->marked,
                                           .record = &embedded->record,
                                           .report = &*report},
                                          out);
  ASSERT_TRUE(written.ok()) << written.ToString();
  const std::string html = *ReadFileToString(out);
  Result<evidence::EmbeddedReport> back = evidence::ExtractReport(html);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_FALSE(back->signature.has_value());
  const nlohmann::json payload = *evidence::ParsePayload(back->payload);
  EXPECT_FALSE(payload["signed"].get<bool>());
  EXPECT_EQ(payload["claim"]["issuer"], "pointmark-lab");
  EXPECT_EQ(payload["decision"], "present");
  EXPECT_EQ(payload["suspect"]["sha256"],
            evidence::Sha256Hex(*ReadFileToString(dir + "/suspect.xyz")));
  EXPECT_EQ(payload["asset"]["key_name"], "owner.key");  // the file's name, not its bytes
  EXPECT_TRUE(payload["views"].is_object());
  EXPECT_NE(html.find("UNSIGNED"), std::string::npos);
  const evidence::Ed25519KeyPair key = *evidence::GenerateEd25519();
  Result<evidence::ReportCheck> check = evidence::CheckReport(html, key.public_key);
  ASSERT_TRUE(check.ok());
  EXPECT_FALSE(check->authentic);
  // An unwritable destination names the file.
  const Status bad = WriteLocalReport({.original_path = dir + "/original.xyz",
                                       .suspect_path = dir + "/suspect.xyz",
                                       .key_path = "k",
                                       .original = &original,
                                       .suspect = &embedded->marked,
                                       .record = &embedded->record,
                                       .report = &*report},
                                      dir + "/no/such/dir/report.html");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("no/such/dir"), std::string::npos) << bad.ToString();
}

}  // namespace
}  // namespace pointmark::lab
