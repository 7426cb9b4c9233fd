// Ed25519 against RFC 8032's vectors, and the offline check of a report
// signed with a real key: any change to the payload, the page or the
// signature fails it.
#include <gtest/gtest.h>

#include "evidence/base64.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/report_check.h"
#include "test_payloads.h"

namespace pointmark::evidence {
namespace {

std::string Unhex(std::string_view hex) {
  std::string out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<char>(std::stoi(std::string(hex.substr(i, 2)), nullptr, 16)));
  }
  return out;
}

// RFC 8032, section 7.1, TEST 1 (empty message) and TEST 2 (one byte).
TEST(Ed25519Test, MatchesTheRfc8032Vectors) {
  const std::string seed1 =
      Unhex("9d61b19deffd5a60ba844af492ec2cc44449c5697b326919703bac031cae7f60");
  const std::string pub1 =
      Unhex("d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a");
  const std::string sig1 = Unhex(
      "e5564300c360ac729086e2cc806e828a84877f1eb8e5d974d873e065224901555fb8821590a33bacc61e39701cf9"
      "b46bd25bf5f0595bbe24655141438e7a100b");
  EXPECT_EQ(*Ed25519PublicKey(seed1), pub1);
  EXPECT_EQ(*Ed25519Sign(seed1, ""), sig1);
  EXPECT_TRUE(Ed25519Verify(pub1, "", sig1));

  const std::string seed2 =
      Unhex("4ccd089b28ff96da9db6c346ec114e0f5b8a319f35aba624da8cf6ed4fb8a6fb");
  const std::string pub2 =
      Unhex("3d4017c3e843895a92b70aa74d1b7ebc9c982ccf2ec4968cc0cd55f12af4660c");
  const std::string sig2 = Unhex(
      "92a009a9f0d4cab8720e820b5f642540a2b27b5416503f8fb3762223ebdb69da085ac1e43e15996e458f3613d0f1"
      "1d8c387b2eaeb4302aeeb00d291612bb0c00");
  EXPECT_EQ(*Ed25519Sign(seed2, "\x72"), sig2);
  EXPECT_TRUE(Ed25519Verify(pub2, "\x72", sig2));
  EXPECT_FALSE(Ed25519Verify(pub2, "\x73", sig2));  // another message
  EXPECT_FALSE(Ed25519Verify(pub1, "\x72", sig2));  // another key
  EXPECT_FALSE(Ed25519Verify(pub2, "\x72", sig2.substr(1)));
  EXPECT_EQ(Ed25519Sign("short", "x").status().code(), StatusCode::kInvalidArgument);
}

TEST(Ed25519Test, PublicKeysRoundTripThroughPemAndOtherTextIsRefused) {
  Result<Ed25519KeyPair> pair = GenerateEd25519();
  ASSERT_TRUE(pair.ok());
  Result<std::string> pem = Ed25519PublicKeyToPem(pair->public_key);
  ASSERT_TRUE(pem.ok());
  EXPECT_EQ(pem->rfind("-----BEGIN PUBLIC KEY-----", 0), 0u) << *pem;
  EXPECT_EQ(*Ed25519PublicKeyFromPem(*pem), pair->public_key);
  EXPECT_EQ(Ed25519PublicKeyFromPem("ply\nformat ascii 1.0\n").status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(Base64Decode(Base64Encode("\x01\x02\x03\x04")).value(), "\x01\x02\x03\x04");
  EXPECT_FALSE(Base64Decode("ab=c").ok());
  EXPECT_FALSE(Base64Decode("abc").ok());
}

class ReportCheckTest : public ::testing::Test {
 protected:
  void SetUp() override {
    key_ = *GenerateEd25519();
    other_ = *GenerateEd25519();
  }
  // The present payload, named as signed by `key_`, and its signed page.
  std::string SignedPage(nlohmann::json doc) {
    doc["claim"]["evidence_key"] = {{"version", 2},
                                    {"public_key_sha256", Sha256Hex(key_.public_key)}};
    payload_ = CanonicalJson(doc);
    ReportSignature sig;
    sig.key_version = 2;
    sig.public_key_sha256 = Sha256Hex(key_.public_key);
    sig.signature_base64 = Base64Encode(*Ed25519Sign(key_.private_seed, payload_));
    return *RenderReportHtml(payload_, sig);
  }
  Ed25519KeyPair key_, other_;
  std::string payload_;
};

TEST_F(ReportCheckTest, AnIntactPageIsAuthenticAndEveryKindOfChangeIsNot) {
  const std::string html = SignedPage(test_payloads::PresentVerifyPayload());
  Result<ReportCheck> ok = CheckReport(html, key_.public_key);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_TRUE(ok->authentic) << ok->problem;
  EXPECT_EQ(ok->decision, "present");
  EXPECT_EQ(ok->key_version, 2);

  Result<ReportCheck> wrong_key = CheckReport(html, other_.public_key);
  ASSERT_TRUE(wrong_key.ok());
  EXPECT_FALSE(wrong_key->authentic);
  EXPECT_NE(wrong_key->problem.find("not by the given key"), std::string::npos);

  // A shown value: the suspect's hash where the page prints it.
  std::string edited = html;
  const size_t at = edited.find(test_payloads::kSuspectSha);
  ASSERT_NE(at, std::string::npos);
  edited[at] = edited[at] == '5' ? '6' : '5';
  Result<ReportCheck> shown = CheckReport(edited, key_.public_key);
  ASSERT_TRUE(shown.ok());
  EXPECT_FALSE(shown->authentic);
  EXPECT_NE(shown->problem.find("something shown was edited"), std::string::npos) << shown->problem;

  // The payload, re-embedded without a new signature.
  nlohmann::json doc = nlohmann::json::parse(payload_);
  doc["decision"] = "absent";
  std::string forged = html;
  const std::string b64 = Base64Encode(payload_);
  forged.replace(forged.find(b64), b64.size(), Base64Encode(CanonicalJson(doc)));
  Result<ReportCheck> resigned = CheckReport(forged, key_.public_key);
  ASSERT_TRUE(resigned.ok());
  EXPECT_FALSE(resigned->authentic);
  EXPECT_NE(resigned->problem.find("signature does not match"), std::string::npos);

  // Cut short, or no report at all: errors, not a verdict.
  EXPECT_EQ(CheckReport(html.substr(0, html.size() - 10), key_.public_key).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(CheckReport("<html><body>hello</body></html>", key_.public_key).status().code(),
            StatusCode::kInvalidArgument);
}

TEST_F(ReportCheckTest, AnUnsignedLabReportIsNeverAuthentic) {
  const std::string payload = CanonicalJson(test_payloads::UnsignedLabPayload());
  const std::string html = *RenderReportHtml(payload, std::nullopt);
  Result<ReportCheck> c = CheckReport(html, key_.public_key);
  ASSERT_TRUE(c.ok());
  EXPECT_FALSE(c->authentic);
  EXPECT_NE(c->problem.find("unsigned"), std::string::npos);
}

}  // namespace
}  // namespace pointmark::evidence
