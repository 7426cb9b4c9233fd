#include "evidence/report_html.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "evidence/claim_payload.h"
#include "evidence/views.h"

#include "test_payloads.h"

namespace pointmark::evidence {
namespace {

using nlohmann::json;
using namespace test_payloads;

std::string Render(const json& doc, const std::optional<ReportSignature>& sig = TestSignature()) {
  Result<std::string> html = RenderReportHtml(CanonicalJson(doc), sig);
  EXPECT_TRUE(html.ok()) << html.status().ToString();
  return html.ok() ? *html : std::string();
}

bool Has(const std::string& html, const std::string& needle) {
  return html.find(needle) != std::string::npos;
}

size_t Count(const std::string& html, const std::string& needle) {
  size_t n = 0;
  for (size_t at = html.find(needle); at != std::string::npos; at = html.find(needle, at + 1)) ++n;
  return n;
}

void ExpectRefused(const json& doc, const std::string& key) {
  Result<std::string> html = RenderReportHtml(CanonicalJson(doc), TestSignature());
  ASSERT_FALSE(html.ok()) << "rendered a payload with a bad " << key;
  EXPECT_EQ(html.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(html.status().message().find(key), std::string::npos) << html.status().message();
}

TEST(ReportHtmlTest, RenderingIsDeterministic) {
  for (const json& doc : {PresentVerifyPayload(), TracePayload(true), IdentifyPayload(false)}) {
    const std::string a = Render(doc);
    EXPECT_EQ(a, Render(doc));
    EXPECT_GT(a.size(), 10000u);
  }
  // The signature is part of the page.
  EXPECT_NE(Render(PresentVerifyPayload()), Render(PresentVerifyPayload(), std::nullopt));
}

TEST(ReportHtmlTest, PageIsSelfContainedWithNoScriptThatRuns) {
  for (const json& doc : {PresentVerifyPayload(), AbsentVerifyPayload(), TracePayload(true),
                          IdentifyPayload(true), UnsignedLabPayload()}) {
    const std::string html = Render(doc);
    for (const char* bad : {"http:", "https:", "<img", "src=", "url(", "@import", "<link",
                            "<iframe", "<object", "onload", "javascript:"}) {
      EXPECT_FALSE(Has(html, bad)) << bad;
    }
    // Exactly the two inert data blocks, nothing else that could run.
    EXPECT_EQ(Count(html, "<script"), 2u);
    EXPECT_EQ(Count(html, "<script type=\"application/octet-stream\" id=\"pointmark-claim-"), 2u);
    EXPECT_TRUE(Has(html, "<svg")) << "no inline picture";
    EXPECT_TRUE(Has(html, "@media print"));
    EXPECT_TRUE(Has(html, "size: A4"));
    EXPECT_TRUE(Has(html, "print-color-adjust: exact"));
    for (const char* id : {"id=\"fig-views\"", "id=\"fig-patches\"", "id=\"fig-null\""}) {
      EXPECT_EQ(Count(html, id), 1u) << id;
    }
    const std::string end = "<!-- end of pointmark claim report -->\n";
    EXPECT_EQ(html.substr(html.size() - end.size()), end);
  }
}

TEST(ReportHtmlTest, PresentVerifyShowsTheDecisionAndWhatWasCompared) {
  const std::string html = Render(PresentVerifyPayload());
  EXPECT_TRUE(Has(html, "Watermark claim report"));
  EXPECT_TRUE(
      Has(html, "The watermark of asset bunny scan.ply (ast_7c9e2b) is PRESENT in the suspect."));
  EXPECT_FALSE(Has(html, "NOT shown"));
  // p = 3.2e-41: floor(-log10 p) = 40.
  EXPECT_TRUE(Has(html,
                  "The chance that a cloud without this watermark scores this high is below "
                  "1 in 10<sup>40</sup>."));
  EXPECT_TRUE(Has(html, "3.2e-41"));
  EXPECT_TRUE(Has(html, "4.1e-19")) << "the distribution-free bound";
  EXPECT_TRUE(Has(html, "0.9375")) << "C_hat";
  EXPECT_TRUE(Has(html, "at most 1e-06. Here it is; the decision recorded is PRESENT."));
  for (const char* sha : {kOriginalSha, kMarkedSha, kSuspectSha}) EXPECT_TRUE(Has(html, sha));
  EXPECT_TRUE(Has(html, "owner-key"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Key version</th><td>2</td>"));
  EXPECT_TRUE(Has(html, "seq 4812, hash <code>" + std::string(kAuditHash) + "</code>"));
  EXPECT_TRUE(Has(html, "Signed by the server's evidence key version 3 (public key SHA-256 <code>" +
                            std::string(kKeySha)));
  EXPECT_FALSE(Has(html, "UNSIGNED"));
  EXPECT_TRUE(Has(html, "recipient <strong>alice</strong>"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Parameter chip_rate</th><td>3</td>"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Parameter prng</th><td>mt19937</td>"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Registration method</th><td>pca+icp</td>"));
  EXPECT_TRUE(Has(html, "<td>0.998</td><td>-0.052</td><td>0.0031</td><td>0.5</td>"))
      << "the registration matrix, first row and translation";
  EXPECT_TRUE(Has(html, "pointmark claims check FILE.html --public-key PUB.pem"));
  // The per-patch table is sorted by index although the payload lists it reversed.
  EXPECT_LT(html.find("<tr><td>0</td><td>400</td>"), html.find("<tr><td>1</td><td>413</td>"));
  // The combined Z (about 40) is beyond the chart's axis, and the page says so.
  EXPECT_TRUE(Has(html, "(off scale)"));
}

TEST(ReportHtmlTest, AbsentVerifySaysNotShownAndGivesTheOdds) {
  const std::string html = Render(AbsentVerifyPayload());
  EXPECT_TRUE(Has(html,
                  "The watermark of asset bunny scan.ply (ast_7c9e2b) is NOT shown to be "
                  "present in the suspect."));
  EXPECT_FALSE(Has(html, "is PRESENT"));
  EXPECT_TRUE(
      Has(html, "scores this high is 0.62: such a score is ordinary without the watermark"));
  EXPECT_TRUE(Has(html, "at most 1e-06. Here it is not; the decision recorded is absent."));
  EXPECT_FALSE(Has(html, "(off scale)")) << "a noise-like Z lies on the chart";
  EXPECT_TRUE(Has(html, "Z = "));
}

TEST(ReportHtmlTest, UnderflowedPValueIsToldFromItsLogarithm) {
  json doc = PresentVerifyPayload();
  doc["result"]["p_value"] = 0.0;
  doc["result"]["log10_p_value"] = -412.34;
  std::string html = Render(doc);
  EXPECT_TRUE(Has(html, "below 1 in 10<sup>412</sup>."));
  EXPECT_TRUE(Has(html, "10<sup>-412.3</sup>"));
  doc["result"]["p_value"] = nullptr;
  html = Render(doc);
  EXPECT_TRUE(Has(html, "below 1 in 10<sup>412</sup>."));
  doc["result"]["p_value"] = 1e-7;  // exactly 10^-7 is not "below" 10^-7
  doc["result"]["log10_p_value"] = -7.0;
  html = Render(doc);
  EXPECT_TRUE(Has(html, "scores this high is 1 in 10<sup>7</sup>."));
}

TEST(ReportHtmlTest, UnsignedReportsCarryTheBanner) {
  const std::string banner = "UNSIGNED: made by pointmark-lab for a local check; not evidence";
  const std::string lab = Render(UnsignedLabPayload(), std::nullopt);
  EXPECT_TRUE(Has(lab, banner));
  EXPECT_FALSE(Has(lab, "Signed by"));
  EXPECT_EQ(Count(lab, "<script"), 1u) << "no signature block";
  // A payload that says signed, shown without its signature, is not evidence either.
  EXPECT_TRUE(Has(Render(PresentVerifyPayload(), std::nullopt), banner));
  // Nor one that says unsigned, whatever signature comes with it.
  EXPECT_TRUE(Has(Render(UnsignedLabPayload(), TestSignature()), banner));
  EXPECT_FALSE(Has(Render(PresentVerifyPayload()), banner));
}

TEST(ReportHtmlTest, TextFromThePayloadIsEscapedAndLongTextCut) {
  json doc = PresentVerifyPayload();
  doc["asset"]["name"] = "<script>alert(1)</script>";
  doc["suspect"]["name"] = "a\"b'c&d<!-- end of pointmark claim report -->";
  doc["asset"]["recipient"] = std::string(5000, 'x');
  const std::string html = Render(doc);
  EXPECT_FALSE(Has(html, "<script>alert"));
  EXPECT_TRUE(Has(html, "&lt;script&gt;alert(1)&lt;/script&gt;"));
  EXPECT_TRUE(Has(html, "a&quot;b&#39;c&amp;d&lt;!-- end of pointmark claim report --&gt;"));
  EXPECT_EQ(Count(html, "<!-- end of pointmark claim report -->"), 1u);
  EXPECT_TRUE(Has(html, std::string(200, 'x') + "..."));
  EXPECT_FALSE(Has(html, std::string(201, 'x')));
  // The payload itself keeps every byte.
  Result<EmbeddedReport> back = ExtractReport(html);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->payload, CanonicalJson(doc));
}

TEST(ReportHtmlTest, ExtractReturnsExactlyThePayloadAndSignature) {
  const std::string payload = CanonicalJson(PresentVerifyPayload());
  const ReportSignature sig = TestSignature();
  Result<std::string> html = RenderReportHtml(payload, sig);
  ASSERT_TRUE(html.ok());
  Result<EmbeddedReport> back = ExtractReport(*html);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->payload, payload);
  ASSERT_TRUE(back->signature.has_value());
  EXPECT_EQ(back->signature->algorithm, sig.algorithm);
  EXPECT_EQ(back->signature->key_version, sig.key_version);
  EXPECT_EQ(back->signature->public_key_sha256, sig.public_key_sha256);
  EXPECT_EQ(back->signature->signature_base64, sig.signature_base64);
  // What the offline check does: the extracted parts render the same page.
  Result<std::string> again = RenderReportHtml(back->payload, back->signature);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *html);

  Result<EmbeddedReport> unsigned_back = ExtractReport(Render(UnsignedLabPayload(), std::nullopt));
  ASSERT_TRUE(unsigned_back.ok());
  EXPECT_EQ(unsigned_back->payload, CanonicalJson(UnsignedLabPayload()));
  EXPECT_FALSE(unsigned_back->signature.has_value());
}

TEST(ReportHtmlTest, ATruncatedReportIsCutShort) {
  const std::string html = Render(PresentVerifyPayload());
  for (size_t cut : {html.size() / 2, html.size() / 10, html.size() - 60, html.size() - 3,
                     html.find("id=\"pointmark-claim-payload\"") + 200}) {
    Result<EmbeddedReport> r = ExtractReport(std::string_view(html).substr(0, cut));
    ASSERT_FALSE(r.ok()) << "cut at " << cut;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("cut short"), std::string::npos) << r.status().message();
  }
}

TEST(ReportHtmlTest, OtherHtmlIsNotAReport) {
  for (const char* text :
       {"", "<!DOCTYPE html><html><body><p>Hello</p></body></html>\n",
        "<html><!-- end of pointmark claim report --></html>", "%PDF-1.4 binary"}) {
    Result<EmbeddedReport> r = ExtractReport(text);
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("not a pointmark claim report"), std::string::npos)
        << r.status().message();
  }
  // A damaged payload block is refused, not returned.
  std::string html = Render(PresentVerifyPayload());
  const size_t at = html.find("id=\"pointmark-claim-payload\">") + 40;
  html[at] = '*';
  EXPECT_EQ(ExtractReport(html).status().code(), StatusCode::kInvalidArgument);
}

TEST(ReportHtmlTest, TraceShowsTheRecipientAndEveryCopy) {
  const std::string html = Render(TracePayload(true));
  EXPECT_TRUE(Has(html, "is PRESENT in the suspect."));
  EXPECT_TRUE(Has(html, "The copy found is the one made for recipient <strong>bob</strong>"));
  EXPECT_TRUE(Has(html, "<td>carol</td><td>scan.carol.ply</td><td>absent</td><td>n/a</td>"));
  EXPECT_TRUE(Has(html, "no eigen cache for this copy"));
  EXPECT_TRUE(Has(html, "1.5e-30"));
  EXPECT_TRUE(Has(html, "below 1 in 10<sup>29</sup>."));
  EXPECT_TRUE(Has(html, "carol&#39;s copy has no eigen cache")) << "the notes";
  // A trace's measurement has no key: coverage only, no z column.
  EXPECT_FALSE(Has(html, "<th>z-score</th>"));
  EXPECT_TRUE(Has(html, "A trace's measurement holds no key's z-scores, so none are drawn."));

  const std::string absent = Render(TracePayload(false));
  EXPECT_TRUE(Has(absent, "is NOT shown to be present in the suspect."));
  EXPECT_TRUE(Has(absent, "No recipient's copy is shown to be present (2 copies tested)."));
}

TEST(ReportHtmlTest, IdentifyShowsTheAssetFoundOrNone) {
  const std::string found = Render(IdentifyPayload(true));
  EXPECT_TRUE(Has(found, "The watermark of escrowed asset dragon.ply (ast_dragon) is PRESENT"));
  EXPECT_TRUE(Has(found, "<td>1</td><td>dragon.ply</td><td>ast_dragon</td><td>present</td>"));
  EXPECT_TRUE(Has(found, "<td>2</td><td>armadillo.ply</td>"));
  EXPECT_TRUE(Has(found, "12 escrowed assets considered"));
  EXPECT_TRUE(Has(found, "<th>z-score</th>")) << "the best candidate's per-patch detail";
  EXPECT_TRUE(Has(found, "2.2e-35"));

  const std::string none = Render(IdentifyPayload(false));
  EXPECT_TRUE(Has(none, "The watermark of no escrowed asset is shown to be present"));
  EXPECT_TRUE(Has(none, "<th scope=\"row\">Asset id</th><td>n/a</td>"));
}

TEST(ReportHtmlTest, MissingOptionalValuesShowNa) {
  json doc = PresentVerifyPayload();
  doc["views"] = nullptr;
  doc["claim"]["audit"] = nullptr;
  doc["claim"].erase("evidence_key");
  doc.erase("p_threshold");
  doc["asset"] = nullptr;
  doc["suspect"] = json::object();
  doc["result"] = {{"decision", "present"},
                   {"p_value", nullptr},
                   {"patches", {{{"index", 0}, {"z_score", nullptr}}, json::object()}}};
  const std::string html = Render(doc);
  EXPECT_TRUE(Has(html, "No picture is available"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Audit entry</th><td>n/a</td>"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Suspect SHA-256</th><td><code>n/a</code></td>"));
  EXPECT_TRUE(Has(html, "<th scope=\"row\">Watermark parameters</th><td>n/a</td>"));
  EXPECT_TRUE(Has(html, "The report gives no p-value (n/a)."));
  EXPECT_TRUE(Has(html, "<dt>Patches tested</dt><dd>n/a</dd>"));
  EXPECT_TRUE(Has(html, "no combined Z is given (n/a)"));
  EXPECT_TRUE(Has(html, "<tr><td>0</td><td>n/a</td>"));

  // The bare minimum ParsePayload accepts still renders.
  json bare = {{"format", "pointmark.claim.v1"},
               {"signed", false},
               {"claim",
                {{"id", "c"},
                 {"kind", "verify"},
                 {"created_at", ""},
                 {"caller", ""},
                 {"issuer", "pointmark-lab"},
                 {"audit", nullptr}}},
               {"decision", "absent"},
               {"asset", nullptr},
               {"suspect", json::object()},
               {"result", json::object()},
               {"views", nullptr}};
  const std::string minimal = Render(bare, std::nullopt);
  EXPECT_TRUE(Has(minimal, "No per-patch detail in this claim."));
  EXPECT_TRUE(Has(minimal, "is NOT shown to be present"));
}

TEST(ReportHtmlTest, WrongFormatOrTypesAreRefusedNamingTheKey) {
  json doc = PresentVerifyPayload();
  doc["format"] = "pointmark.claim.v0";
  ExpectRefused(doc, "format");
  EXPECT_EQ(RenderReportHtml("not json", std::nullopt).status().code(),
            StatusCode::kInvalidArgument);

  doc = PresentVerifyPayload();
  doc["signed"] = "yes";
  ExpectRefused(doc, "signed");
  doc = PresentVerifyPayload();
  doc["claim"]["id"] = 7;
  ExpectRefused(doc, "id");
  doc = PresentVerifyPayload();
  doc["result"] = json::array();
  ExpectRefused(doc, "result");
  doc = PresentVerifyPayload();
  doc["result"]["patches"][2]["z_score"] = "high";
  ExpectRefused(doc, "result.patches[2].z_score");
  doc = PresentVerifyPayload();
  doc["asset"]["params"] = "bits=16";
  ExpectRefused(doc, "asset.params");
  doc = PresentVerifyPayload();
  doc["claim"]["audit"]["seq"] = "4812";
  ExpectRefused(doc, "claim.audit.seq");
  doc = TracePayload(true);
  doc["result"]["copies"][1]["recipient"] = json::array();
  ExpectRefused(doc, "result.copies[1].recipient");
  doc = IdentifyPayload(true);
  doc["result"]["candidates"][0]["verify_report"]["combined_z"] = true;
  ExpectRefused(doc, "result.candidates[0].verify_report.combined_z");
  doc = PresentVerifyPayload();
  doc["views"]["original"] = "!!!!";
  ExpectRefused(doc, "views.original");
  doc = PresentVerifyPayload();
  doc["p_threshold"] = "1e-6";
  ExpectRefused(doc, "p_threshold");
}

TEST(ReportHtmlTest, ExtremeViewsStayInsideTheirPanels) {
  Views v;
  v.bbox_min = {-1.7e308, 0, 0};
  v.bbox_max = {1.7e308, 0, 1e-300};  // x's extent overflows, y has none
  v.original = {{0, 0, 0}, {1, 0, 0}};
  v.suspect = {{0, 0, 0}};
  v.suspect_evidence = {3.0f};
  json doc = PresentVerifyPayload();
  doc["views"] = *EncodeViews(v);
  const std::string html = Render(doc);
  const size_t begin = html.find("<figure id=\"fig-views\">");
  const std::string figure = html.substr(begin, html.find("</figure>", begin) - begin);
  EXPECT_EQ(Count(figure, "stroke=\"#a9aeb5\""), 3u);
  EXPECT_FALSE(Has(figure, "nan"));
  EXPECT_FALSE(Has(figure, "inf"));
}

TEST(ReportHtmlTest, ViewsAreDrawnColouredByEvidence) {
  const std::string present = Render(PresentVerifyPayload());
  const std::string absent = Render(AbsentVerifyPayload());
  // Three panels of dots; the strongest bin of the ramp only where evidence is strong.
  EXPECT_EQ(Count(present, "stroke=\"#a9aeb5\""), 3u) << "original points in every view";
  EXPECT_TRUE(Has(present, "stroke=\"#4d4d4d\" stroke-width=\"2.4\"")) << "points in no patch";
  EXPECT_TRUE(Has(present, "stroke=\"#cd4e45\" stroke-width=\"2.4\"")) << "z = 9";
  EXPECT_FALSE(Has(absent, "stroke=\"#cd4e45\" stroke-width=\"2.4\""));
  EXPECT_TRUE(Has(present, "1440 of 1440 sampled suspect points and 2000 of 2000"));
  json no_views = PresentVerifyPayload();
  no_views["views"] = nullptr;
  const std::string none = Render(no_views);
  EXPECT_TRUE(Has(none, "No picture is available"));
  EXPECT_FALSE(Has(none, "stroke=\"#a9aeb5\""));
}

}  // namespace
}  // namespace pointmark::evidence
