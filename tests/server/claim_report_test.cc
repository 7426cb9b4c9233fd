// Issue 13 end to end: the real server signs every claim, `pointmark claims
// report` writes the page, and `pointmark claims check` checks it offline
// with the public key from `keys evidence-public-key`.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

#include "../evidence/chromium.h"
#include "core/io/cloud_io.h"
#include "evidence/base64.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/report_html.h"
#include "server_process.h"
#include "server_test_util.h"

namespace pointmark::server {
namespace {

using testing::ServerProcess;
using testing::SmoothSurfacePly;
using testing::TempDir;

class ClaimReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists(POINTMARK_CLIENT_BIN)) GTEST_SKIP() << "no client binary";
    server_ = std::make_unique<ServerProcess>(dir_.path() + "/data");
    admin_ = server_->Init();
    ASSERT_TRUE(server_->Start()) << server_->Log();
  }

  // Runs the client; returns its exit code, stdout in *out.
  int Client(const std::string& args, std::string* out = nullptr) {
    std::string ignored;
    return testing::RunCommand(std::string(POINTMARK_CLIENT_BIN) + " --server " +
                                   server_->address() + " --token " + admin_ + " " + args +
                                   " 2>/dev/null",
                               out != nullptr ? out : &ignored);
  }
  std::string Path(const std::string& name) const { return dir_.path() + "/" + name; }

  // Embeds a generated surface; returns the asset id and writes the marked copy.
  std::string Embed(const std::string& name, const std::string& marked) {
    EXPECT_TRUE(WriteStringToFile(Path(name), SmoothSurfacePly(4000, 41)).ok());
    std::string out;
    EXPECT_EQ(Client("embed " + Path(name) + " --out " + Path(marked) +
                         " --bits 16 --chip-rate 3 --freq-usage 10 --json",
                     &out),
              0)
        << out;
    return nlohmann::json::parse(out, nullptr, false).value("asset_id", "");
  }
  // Verifies `file` against `asset`; returns the claim id.
  std::string Verify(const std::string& file, const std::string& asset, int expect_exit) {
    std::string out;
    EXPECT_EQ(Client("verify " + Path(file) + " --asset " + asset + " --json", &out), expect_exit)
        << out;
    return nlohmann::json::parse(out, nullptr, false).value("claim_id", "");
  }
  int Check(const std::string& report, const std::string& key, std::string* out = nullptr) {
    return Client("claims check " + Path(report) + " --public-key " + Path(key), out);
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
  std::string admin_;
};

// Replaces the first `from` in `text` (which must hold it) by `to`.
std::string ReplaceOnce(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// A digit of `s` changed to another one.
std::string OtherDigit(std::string s) {
  for (char& c : s) {
    if (c >= '0' && c <= '9') {
      c = c == '9' ? '1' : static_cast<char>(c + 1);
      return s;
    }
  }
  ADD_FAILURE() << "no digit in " << s;
  return s;
}

TEST_F(ClaimReportTest, ASignedReportChecksOfflineAndAnyChangeToItFailsTheCheck) {
  const std::string asset = Embed("a.ply", "a-marked.ply");
  ASSERT_EQ(asset.rfind("ast_", 0), 0u);
  const std::string present = Verify("a-marked.ply", asset, 0);
  ASSERT_EQ(present.rfind("clm_", 0), 0u);
  ASSERT_TRUE(WriteStringToFile(Path("other.ply"), SmoothSurfacePly(4000, 42, 2.0)).ok());
  const std::string absent = Verify("other.ply", asset, 1);
  ASSERT_EQ(absent.rfind("clm_", 0), 0u);

  ASSERT_EQ(Client("keys evidence-public-key --out " + Path("v1.pem")), 0);
  for (const auto& [claim, decision] : {std::pair{present, "present"}, {absent, "absent"}}) {
    SCOPED_TRACE(decision);
    const std::string report = std::string(decision) + ".html";
    ASSERT_EQ(Client("claims report " + claim + " --out " + Path(report)), 0);
    std::string out;
    EXPECT_EQ(Check(report, "v1.pem", &out), 0) << out;
    EXPECT_NE(out.find("authentic: claim " + claim + " (" + decision + ")"), std::string::npos)
        << out;
  }

  const std::string html = testing::ReadWholeFile(Path("present.html"));
  Result<evidence::EmbeddedReport> embedded = evidence::ExtractReport(html);
  ASSERT_TRUE(embedded.ok()) << embedded.status().ToString();
  nlohmann::json payload = nlohmann::json::parse(embedded->payload);
  EXPECT_EQ(payload["claim"]["id"], present);
  EXPECT_EQ(payload["decision"], "present");
  EXPECT_EQ(payload["asset"]["id"], asset);
  EXPECT_TRUE(payload["views"].is_object());  // the pictures' points are signed too
  const std::string suspect_sha = payload["suspect"]["sha256"];
  const std::string b64 = evidence::Base64Encode(embedded->payload);
  ASSERT_NE(html.find(b64), std::string::npos);

  struct Tamper {
    std::string what;
    std::string html;
  };
  std::vector<Tamper> tampers;
  // What a reader sees: the suspect's hash on the page, the decision word.
  tampers.push_back({"a shown hash", ReplaceOnce(html, suspect_sha, OtherDigit(suspect_sha))});
  tampers.push_back({"the shown decision", ReplaceOnce(html, "PRESENT", "ABSENT")});
  // What is signed: one digit of the p-value in the payload, re-encoded.
  {
    // One digit of the p-value as the signed bytes spell it.
    std::string edited = embedded->payload;
    const size_t p_at = edited.find("\"p_value\":", edited.find("\"result\":"));
    ASSERT_NE(p_at, std::string::npos);
    const size_t digit = edited.find_first_of("0123456789", p_at + 10);
    edited[digit] = edited[digit] == '9' ? '1' : static_cast<char>(edited[digit] + 1);
    tampers.push_back({"one digit of the signed p-value",
                       ReplaceOnce(html, b64, evidence::Base64Encode(edited))});
    nlohmann::json flipped = payload;
    flipped["decision"] = "absent";
    tampers.push_back(
        {"the signed decision",
         ReplaceOnce(html, b64, evidence::Base64Encode(evidence::CanonicalJson(flipped)))});
  }
  // The signature itself.
  ASSERT_TRUE(embedded->signature.has_value());
  const std::string sig = embedded->signature->signature_base64;
  const std::string head = sig.substr(0, 8);
  tampers.push_back(
      {"the signature", ReplaceOnce(html, head, head == "AAAAAAAA" ? "BBBBBBBB" : "AAAAAAAA")});
  for (const Tamper& t : tampers) {
    SCOPED_TRACE(t.what);
    ASSERT_NE(t.html, html);
    ASSERT_TRUE(WriteStringToFile(Path("tampered.html"), t.html).ok());
    std::string out;
    EXPECT_EQ(Check("tampered.html", "v1.pem", &out), 1) << out;
    EXPECT_NE(out.find("NOT authentic"), std::string::npos) << out;
  }

  // Not a report, or cut short: exit 3.
  ASSERT_TRUE(WriteStringToFile(Path("cut.html"), html.substr(0, html.size() / 2)).ok());
  EXPECT_EQ(Check("cut.html", "v1.pem"), 3);
  EXPECT_EQ(Check("a.ply", "v1.pem"), 3);
  EXPECT_EQ(Check("present.html", "a.ply"), 3);  // not a PEM key
  // An unknown claim: exit 6 (NOT_FOUND).
  EXPECT_EQ(Client("claims report clm_0000000000000000 --out " + Path("none.html")), 6);
  EXPECT_FALSE(std::filesystem::exists(Path("none.html")));

  // docs/evidence.md shows these two reports: with POINTMARK_REPORT_SCREENSHOT_DIR
  // set, the browser takes their full-page pictures.
  const char* shots = std::getenv("POINTMARK_REPORT_SCREENSHOT_DIR");
  const std::string chromium = pointmark::testing::FindOnPath("chromium");
  if (shots != nullptr && *shots != '\0' && !chromium.empty()) {
    for (const char* name : {"present", "absent"}) {
      const std::string png = std::string(shots) + "/report-" + name + ".png";
      EXPECT_TRUE(pointmark::testing::RunChromium(
          chromium, Path(std::string(name) + ".html"), "--screenshot='" + png + "'", "1000,4200",
          Path(std::string("profile-") + name), Path("chromium.log")))
          << testing::ReadWholeFile(Path("chromium.log"));
    }
  }
}

// After a rotation, old reports still check against their own (version 1)
// key and fail against the new one; new claims are signed by version 2.
TEST_F(ClaimReportTest, AReportSignedBeforeARotationChecksWithItsOwnKey) {
  const std::string asset = Embed("a.ply", "a-marked.ply");
  const std::string before = Verify("a-marked.ply", asset, 0);
  ASSERT_EQ(Client("claims report " + before + " --out " + Path("before.html")), 0);
  ASSERT_EQ(Client("keys evidence-public-key --out " + Path("v1.pem")), 0);
  std::string out;
  ASSERT_EQ(Client("keys rotate-evidence --json", &out), 0) << out;
  EXPECT_EQ(nlohmann::json::parse(out, nullptr, false).value("version", 0), 2) << out;
  ASSERT_EQ(Client("keys evidence-public-key --out " + Path("v2.pem")), 0);
  ASSERT_EQ(Client("keys evidence-public-key --version 1 --out " + Path("v1-again.pem")), 0);
  EXPECT_EQ(testing::ReadWholeFile(Path("v1.pem")), testing::ReadWholeFile(Path("v1-again.pem")));
  EXPECT_NE(testing::ReadWholeFile(Path("v1.pem")), testing::ReadWholeFile(Path("v2.pem")));

  EXPECT_EQ(Check("before.html", "v1.pem"), 0);
  EXPECT_EQ(Check("before.html", "v2.pem", &out), 1);
  EXPECT_NE(out.find("evidence key version 1"), std::string::npos) << out;
  const std::string after = Verify("a-marked.ply", asset, 0);
  ASSERT_EQ(Client("claims report " + after + " --out " + Path("after.html")), 0);
  EXPECT_EQ(Check("after.html", "v2.pem"), 0);
  EXPECT_EQ(Check("after.html", "v1.pem"), 1);
  EXPECT_EQ(Client("keys evidence-public-key --version 9"), 6);
}

// Trace and Identify claims are signed too, and their pages show the
// suspect over the original, coloured by the copy's or candidate's evidence.
TEST_F(ClaimReportTest, TraceAndIdentifyClaimsAreSignedWithTheirPictures) {
  const std::string asset = Embed("a.ply", "a-marked.ply");
  ASSERT_EQ(Client("keys evidence-public-key --out " + Path("pub.pem")), 0);
  for (const std::string kind : {"trace", "identify"}) {
    SCOPED_TRACE(kind);
    std::string out;
    const std::string args = kind == "trace" ? " --asset " + asset : std::string();
    ASSERT_EQ(Client(kind + " " + Path("a-marked.ply") + args + " --json", &out), 0) << out;
    const std::string claim = nlohmann::json::parse(out, nullptr, false).value("claim_id", "");
    ASSERT_EQ(claim.rfind("clm_", 0), 0u) << out;
    const std::string page = kind + ".html";
    ASSERT_EQ(Client("claims report " + claim + " --out " + Path(page)), 0);
    EXPECT_EQ(Check(page, "pub.pem", &out), 0) << out;
    Result<evidence::EmbeddedReport> embedded =
        evidence::ExtractReport(testing::ReadWholeFile(Path(page)));
    ASSERT_TRUE(embedded.ok()) << embedded.status().ToString();
    const nlohmann::json payload = nlohmann::json::parse(embedded->payload);
    EXPECT_EQ(payload["claim"]["kind"], kind);
    EXPECT_EQ(payload["decision"], "present");
    EXPECT_TRUE(payload["views"].is_object()) << kind << " claims carry their pictures";
  }
}

}  // namespace
}  // namespace pointmark::server
