#include "evidence/report_html.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "evidence/base64.h"
#include "evidence/claim_payload.h"
#include "evidence/ed25519.h"
#include "evidence/views.h"

namespace pointmark::evidence {
namespace {

using nlohmann::json;

// The markers ExtractReport looks for. Every text taken from the payload is
// HTML-escaped, so none of them can appear anywhere else in the page.
constexpr std::string_view kStartMarker =
    "<meta name=\"generator\" content=\"pointmark claim report\">";
constexpr std::string_view kPayloadOpen =
    "<script type=\"application/octet-stream\" id=\"pointmark-claim-payload\">";
constexpr std::string_view kSignatureOpen =
    "<script type=\"application/octet-stream\" id=\"pointmark-claim-signature\">";
constexpr std::string_view kScriptClose = "</script>";
constexpr std::string_view kEndMarker = "<!-- end of pointmark claim report -->";

constexpr size_t kMaxShown = 200;        // longer strings are cut on the page, not in the payload
constexpr size_t kMaxViewPoints = 4000;  // per cloud: bounds the page whatever the payload holds
constexpr const char* kNa = "n/a";

// ---------------------------------------------------------------- text

// HTML-escaped; line breaks and tabs become spaces and other control bytes
// '?', so that nothing invisible hides in a value.
std::string Escape(std::string_view s) {
  static constexpr std::array<std::pair<char, std::string_view>, 5> kEntities = {
      {{'&', "&amp;"}, {'<', "&lt;"}, {'>', "&gt;"}, {'"', "&quot;"}, {'\'', "&#39;"}}};
  std::string out;
  out.reserve(s.size() + 16);
  for (char c : s) {
    auto entity = std::find_if(kEntities.begin(), kEntities.end(),
                               [c](const auto& e) { return e.first == c; });
    const auto u = static_cast<unsigned char>(c);
    if (entity != kEntities.end()) {
      out += entity->second;
    } else if (c == '\n' || c == '\r' || c == '\t') {
      out += ' ';
    } else {
      out += (u < 0x20 || u == 0x7f) ? '?' : c;
    }
  }
  return out;
}

// At most kMaxShown bytes, never inside a UTF-8 sequence, "..." when cut.
std::string Cut(std::string_view s) {
  if (s.size() <= kMaxShown) return std::string(s);
  size_t end = kMaxShown;
  while (end > 0 && (static_cast<unsigned char>(s[end]) & 0xC0) == 0x80) --end;
  return std::string(s.substr(0, end)) + "...";
}

std::string Text(std::string_view s) { return Escape(Cut(s)); }

// Strips the sign of a zero ("-0.0" -> "0.0"): one value, one spelling.
std::string Unsign(std::string s) {
  if (!s.empty() && s[0] == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

// Like printf "%.<precision>g" but independent of the process locale.
std::string Num(double v, int precision = 4) {
  if (!std::isfinite(v)) return kNa;
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, precision);
  return Unsign(std::string(buf, res.ptr));
}

std::string Fixed(double v, int decimals) {
  if (!std::isfinite(v)) return kNa;
  char buf[400];  // fixed notation of a double needs at most ~330 characters
  auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed, decimals);
  return Unsign(std::string(buf, res.ptr));
}

// SVG coordinates: one decimal, none when it is a whole number.
std::string Px(double v) {
  const double r = std::round(v * 10) / 10;
  if (r == std::floor(r)) return Fixed(r, 0);
  return Fixed(r, 1);
}

// SVG elements; `attrs` are extra attributes, already escaped.
std::string With(std::string_view attrs) {
  return attrs.empty() ? std::string() : " " + std::string(attrs);
}

std::string SvgOpen(int width, int height, std::string_view label) {
  const std::string w = std::to_string(width), h = std::to_string(height);
  return "<svg viewBox=\"0 0 " + w + " " + h + "\" width=\"" + w + "\" height=\"" + h +
         "\" role=\"img\" aria-label=\"" + std::string(label) + "\">\n";
}

std::string SvgRect(double x, double y, double w, double h, std::string_view attrs = "") {
  return "<rect x=\"" + Px(x) + "\" y=\"" + Px(y) + "\" width=\"" + Px(w) + "\" height=\"" + Px(h) +
         "\"" + With(attrs) + "/>\n";
}

std::string SvgLine(double x1, double y1, double x2, double y2, std::string_view attrs) {
  return "<line x1=\"" + Px(x1) + "\" y1=\"" + Px(y1) + "\" x2=\"" + Px(x2) + "\" y2=\"" + Px(y2) +
         "\"" + With(attrs) + "/>\n";
}

// `anchor` is "start", "middle" or "end"; `html` is escaped text.
std::string SvgText(double x, double y, int size, std::string_view anchor, std::string_view html,
                    std::string_view attrs = "") {
  std::string s =
      "<text x=\"" + Px(x) + "\" y=\"" + Px(y) + "\" font-size=\"" + std::to_string(size) + "\"";
  if (anchor != "start") s += " text-anchor=\"" + std::string(anchor) + "\"";
  return s + With(attrs) + ">" + std::string(html) + "</text>\n";
}

// ---------------------------------------------------------------- JSON access

// The value at `key`, or nullptr when it is absent or null (the page shows "n/a").
const json* Get(const json* obj, const char* key) {
  if (obj == nullptr || !obj->is_object()) return nullptr;
  auto it = obj->find(key);
  if (it == obj->end() || it->is_null()) return nullptr;
  return &*it;
}

std::optional<double> Double(const json* v) {
  if (v == nullptr || !v->is_number()) return std::nullopt;
  const double d = v->get<double>();
  if (!std::isfinite(d)) return std::nullopt;
  return d;
}

std::optional<int64_t> Int(const json* v) {
  if (v == nullptr || !v->is_number_integer()) return std::nullopt;
  return v->get<int64_t>();
}

std::string Str(const json* v) {
  return (v != nullptr && v->is_string()) ? v->get<std::string>() : std::string();
}

// Any value as escaped page text.
std::string Show(const json* v, int precision = 6) {
  if (v == nullptr) return kNa;
  if (v->is_string()) {
    const auto& s = v->get_ref<const std::string&>();
    return s.empty() ? "(none)" : Text(s);
  }
  if (v->is_boolean()) return v->get<bool>() ? "yes" : "no";
  if (v->is_number_unsigned()) return std::to_string(v->get<uint64_t>());
  if (v->is_number_integer()) return std::to_string(v->get<int64_t>());
  if (v->is_number()) return Num(v->get<double>(), precision);
  return Text(v->dump(-1, ' ', false, json::error_handler_t::replace));
}

std::vector<const json*> Elements(const json* arr) {
  std::vector<const json*> out;
  if (arr == nullptr || !arr->is_array()) return out;
  for (const json& e : *arr) out.push_back(&e);
  return out;
}

const json* First(const json* arr) {
  return (arr != nullptr && arr->is_array() && !arr->empty()) ? &(*arr)[0] : nullptr;
}

// ---------------------------------------------------------------- validation

enum class Kind { kString, kNumber, kInteger, kBool, kObject, kArray };
struct Field {
  const char* key;
  Kind kind;
};

bool Is(const json& v, Kind kind) {
  switch (kind) {
    case Kind::kString:
      return v.is_string();
    case Kind::kNumber:
      return v.is_number();
    case Kind::kInteger:
      return v.is_number_integer();
    case Kind::kBool:
      return v.is_boolean();
    case Kind::kObject:
      return v.is_object();
    case Kind::kArray:
      return v.is_array();
  }
  return false;
}

const char* KindName(Kind kind) {
  static constexpr std::array<const char*, 6> kNames = {"a string",  "a number",  "an integer",
                                                        "a boolean", "an object", "an array"};
  return kNames[static_cast<size_t>(kind)];
}

Status Refuse(const std::string& path, const char* what) {
  return InvalidArgument("claim payload: " + path + " must be " + what);
}

std::string Join(const std::string& path, const char* key) {
  return path.empty() ? std::string(key) : path + "." + key;
}

// Absent or null is fine (the page says "n/a"); another type is refused,
// naming the key, because the page would show something else than was meant.
Status CheckFields(const json* obj, const std::string& path, std::initializer_list<Field> fields) {
  if (obj == nullptr) return Status::Ok();
  if (!obj->is_object()) return Refuse(path.empty() ? "the payload" : path, "an object");
  for (const Field& f : fields) {
    const json* v = Get(obj, f.key);
    if (v != nullptr && !Is(*v, f.kind)) return Refuse(Join(path, f.key), KindName(f.kind));
  }
  return Status::Ok();
}

Status CheckEach(const json* arr, const std::string& path,
                 const std::function<Status(const json*, const std::string&)>& check) {
  size_t i = 0;
  for (const json* e : Elements(arr)) {
    PM_RETURN_IF_ERROR(check(e, path + "[" + std::to_string(i++) + "]"));
  }
  return Status::Ok();
}

Status CheckNumberArray(const json* arr, const std::string& path) {
  return CheckEach(arr, path, [](const json* e, const std::string& at) {
    return (e->is_number() || e->is_null()) ? Status::Ok() : Refuse(at, "a number");
  });
}

Status CheckPatch(const json* patch, const std::string& path) {
  if (!patch->is_object()) return Refuse(path, "an object");
  return CheckFields(patch, path,
                     {{"index", Kind::kInteger},
                      {"points", Kind::kInteger},
                      {"coverage", Kind::kNumber},
                      {"missing", Kind::kBool},
                      {"correlation", Kind::kNumber},
                      {"erasures", Kind::kInteger},
                      {"z_score", Kind::kNumber},
                      {"p_value", Kind::kNumber}});
}

// A VerifyReportToJson object (core/report_json.h).
Status CheckVerifyReport(const json* report, const std::string& path) {
  PM_RETURN_IF_ERROR(CheckFields(report, path,
                                 {{"decision", Kind::kString},
                                  {"p_value", Kind::kNumber},
                                  {"log10_p_value", Kind::kNumber},
                                  {"p_value_bound", Kind::kNumber},
                                  {"c_hat", Kind::kNumber},
                                  {"c_pooled", Kind::kNumber},
                                  {"paper_rule_present", Kind::kBool},
                                  {"combined_z", Kind::kNumber},
                                  {"patches_tested", Kind::kInteger},
                                  {"registration", Kind::kString},
                                  {"registration_rms", Kind::kNumber},
                                  {"registration_overlap", Kind::kNumber},
                                  {"registration_note", Kind::kString},
                                  {"registration_linear", Kind::kArray},
                                  {"registration_translation", Kind::kArray},
                                  {"patches", Kind::kArray}}));
  PM_RETURN_IF_ERROR(
      CheckNumberArray(Get(report, "registration_linear"), path + ".registration_linear"));
  PM_RETURN_IF_ERROR(CheckNumberArray(Get(report, "registration_translation"),
                                      path + ".registration_translation"));
  return CheckEach(Get(report, "patches"), path + ".patches", CheckPatch);
}

Status CheckTraceResult(const json* result) {
  PM_RETURN_IF_ERROR(CheckFields(result, "result",
                                 {{"copies", Kind::kArray},
                                  {"copies_tested", Kind::kInteger},
                                  {"measured", Kind::kObject},
                                  {"registration", Kind::kString},
                                  {"registration_rms", Kind::kNumber},
                                  {"notes", Kind::kArray}}));
  PM_RETURN_IF_ERROR(CheckVerifyReport(Get(result, "measured"), "result.measured"));
  return CheckEach(Get(result, "copies"), "result.copies",
                   [](const json* c, const std::string& at) {
                     if (!c->is_object()) return Refuse(at, "an object");
                     return CheckFields(c, at,
                                        {{"asset_id", Kind::kString},
                                         {"name", Kind::kString},
                                         {"recipient", Kind::kString},
                                         {"key_name", Kind::kString},
                                         {"key_version", Kind::kInteger},
                                         {"tested", Kind::kBool},
                                         {"decision", Kind::kString},
                                         {"p_value", Kind::kNumber},
                                         {"log10_p_value", Kind::kNumber},
                                         {"c_hat", Kind::kNumber},
                                         {"c_pooled", Kind::kNumber},
                                         {"note", Kind::kString}});
                   });
}

Status CheckIdentifyResult(const json* result) {
  PM_RETURN_IF_ERROR(CheckFields(result, "result",
                                 {{"candidates", Kind::kArray},
                                  {"assets_considered", Kind::kInteger},
                                  {"notes", Kind::kArray}}));
  return CheckEach(Get(result, "candidates"), "result.candidates",
                   [](const json* c, const std::string& at) {
                     if (!c->is_object()) return Refuse(at, "an object");
                     PM_RETURN_IF_ERROR(CheckFields(c, at,
                                                    {{"asset_id", Kind::kString},
                                                     {"name", Kind::kString},
                                                     {"decision", Kind::kString},
                                                     {"p_value", Kind::kNumber},
                                                     {"log10_p_value", Kind::kNumber},
                                                     {"rank", Kind::kInteger},
                                                     {"tested", Kind::kBool},
                                                     {"c_hat", Kind::kNumber},
                                                     {"note", Kind::kString},
                                                     {"verify_report", Kind::kObject}}));
                     return CheckVerifyReport(Get(c, "verify_report"), at + ".verify_report");
                   });
}

// The types of everything the page reads beyond ParsePayload's envelope.
Status CheckPayload(const json& doc) {
  PM_RETURN_IF_ERROR(CheckFields(&doc, "", {{"p_threshold", Kind::kNumber}}));
  const json* claim = Get(&doc, "claim");
  PM_RETURN_IF_ERROR(CheckFields(claim, "claim",
                                 {{"id", Kind::kString},
                                  {"kind", Kind::kString},
                                  {"audit", Kind::kObject},
                                  {"evidence_key", Kind::kObject}}));
  PM_RETURN_IF_ERROR(CheckFields(Get(claim, "audit"), "claim.audit",
                                 {{"seq", Kind::kInteger}, {"hash", Kind::kString}}));
  PM_RETURN_IF_ERROR(
      CheckFields(Get(claim, "evidence_key"), "claim.evidence_key",
                  {{"version", Kind::kInteger}, {"public_key_sha256", Kind::kString}}));
  PM_RETURN_IF_ERROR(CheckFields(Get(&doc, "asset"), "asset",
                                 {{"id", Kind::kString},
                                  {"name", Kind::kString},
                                  {"recipient", Kind::kString},
                                  {"original_sha256", Kind::kString},
                                  {"marked_sha256", Kind::kString},
                                  {"original_points", Kind::kInteger},
                                  {"key_name", Kind::kString},
                                  {"key_version", Kind::kInteger},
                                  {"params", Kind::kObject}}));
  PM_RETURN_IF_ERROR(CheckFields(
      Get(&doc, "suspect"), "suspect",
      {{"name", Kind::kString}, {"sha256", Kind::kString}, {"points", Kind::kInteger}}));
  const json* result = Get(&doc, "result");
  const std::string kind = Str(Get(claim, "kind"));
  if (kind == "trace") return CheckTraceResult(result);
  if (kind == "identify") return CheckIdentifyResult(result);
  return CheckVerifyReport(result, "result");
}

// ---------------------------------------------------------------- the page model

struct Page {
  const json* doc = nullptr;
  const json* claim = nullptr;
  const json* asset = nullptr;
  const json* result = nullptr;
  std::string kind;
  bool present = false;
  bool is_signed = false;
  // The VerifyReportToJson-shaped report behind the pictures (patches,
  // registration, combined_z): the result itself, a trace's measurement, or
  // the best identify candidate's verify_report.
  const json* report = nullptr;
  // Where the decision's own statistics live (p_value, log10_p_value, c_hat):
  // the result, the best traced copy, or the best candidate.
  const json* headline = nullptr;
  // The report's per-patch z-scores belong to a key (not so a trace's measurement).
  bool patch_z = true;
  std::optional<Views> views;
  std::optional<ReportSignature> signature;
};

// The decision's statistic `key`: from the headline, else from the report.
const json* Stat(const Page& page, const char* key) {
  const json* v = Get(page.headline, key);
  return v != nullptr ? v : Get(page.report, key);
}

Result<Page> MakePage(const json& doc, const std::optional<ReportSignature>& signature) {
  Page page;
  page.doc = &doc;
  page.claim = Get(&doc, "claim");
  page.asset = Get(&doc, "asset");
  page.result = Get(&doc, "result");
  page.kind = Str(Get(page.claim, "kind"));
  page.present = Str(Get(&doc, "decision")) == "present";
  const json* is_signed = Get(&doc, "signed");
  page.is_signed = is_signed != nullptr && is_signed->is_boolean() && is_signed->get<bool>() &&
                   signature.has_value();
  page.signature = signature;
  if (page.kind == "trace") {
    page.report = Get(page.result, "measured");
    page.headline = First(Get(page.result, "copies"));
    page.patch_z = false;
  } else if (page.kind == "identify") {
    page.headline = First(Get(page.result, "candidates"));
    page.report = Get(page.headline, "verify_report");
  } else {
    page.report = page.result;
    page.headline = page.result;
  }
  if (const json* views = Get(&doc, "views")) {
    Result<Views> decoded = DecodeViews(*views);
    if (!decoded.ok()) return InvalidArgument("claim payload: views." + decoded.status().message());
    page.views = std::move(decoded).value();
  }
  return page;
}

// ---------------------------------------------------------------- words

std::string AssetLabel(const json* asset) {
  if (asset == nullptr) return kNa;
  return Show(Get(asset, "name")) + " (" + Show(Get(asset, "id")) + ")";
}

std::string DecisionSentence(const Page& page) {
  if (page.kind == "identify") {
    if (page.present) {
      return "The watermark of escrowed asset " + AssetLabel(page.asset) +
             " is PRESENT in the suspect.";
    }
    return "The watermark of no escrowed asset is shown to be present in the suspect.";
  }
  return "The watermark of asset " + AssetLabel(page.asset) +
         (page.present ? " is PRESENT in the suspect."
                       : " is NOT shown to be present in the suspect.");
}

const json* FirstPresentCopy(const Page& page) {
  for (const json* c : Elements(Get(page.result, "copies"))) {
    if (Str(Get(c, "decision")) == "present") return c;
  }
  return nullptr;
}

std::string DecisionDetail(const Page& page) {
  if (page.kind == "trace") {
    if (const json* copy = FirstPresentCopy(page)) {
      return "The copy found is the one made for recipient <strong>" +
             Show(Get(copy, "recipient")) + "</strong> (copy " + Show(Get(copy, "name")) + ", " +
             Show(Get(copy, "asset_id")) + ").";
    }
    return "No recipient's copy is shown to be present (" +
           Show(Get(page.result, "copies_tested")) + " copies tested).";
  }
  if (page.kind == "identify") {
    std::string s = Show(Get(page.result, "assets_considered")) + " escrowed assets considered.";
    if (!page.present && page.headline != nullptr) {
      s += " The best match by shape, " + Show(Get(page.headline, "name")) + " (" +
           Show(Get(page.headline, "asset_id")) + "), is not shown to carry its watermark.";
    }
    return s;
  }
  const std::string recipient = Str(Get(page.asset, "recipient"));
  if (recipient.empty()) return "";
  return "The marked copy tested for was made for recipient <strong>" + Text(recipient) +
         "</strong>.";
}

// "3.2e-09"; from log10 p when p underflowed to 0 (or was not given).
std::string PValueText(std::optional<double> p, std::optional<double> log10p) {
  if (p.has_value() && *p > 0) return Num(*p);
  if (log10p.has_value()) {
    return "10<sup>" + Fixed(*log10p, 1) + "</sup> (log10 p = " + Num(*log10p, 6) +
           "; too small for a double)";
  }
  if (p.has_value()) return "0 (below the smallest double)";
  return kNa;
}

std::string PValueMeaning(std::optional<double> p, std::optional<double> log10p) {
  const char* lead = "The chance that a cloud without this watermark scores this high is ";
  std::optional<double> minus_log10;
  if (log10p.has_value()) {
    minus_log10 = -*log10p;
  } else if (p.has_value() && *p > 0) {
    minus_log10 = -std::log10(*p);
  }
  if (!minus_log10.has_value()) {
    if (p.has_value()) return std::string(lead) + "below 1 in 10<sup>307</sup>.";
    return "The report gives no p-value (n/a).";
  }
  const double k = std::floor(*minus_log10);
  if (k >= 1) {
    return std::string(lead) + (*minus_log10 > k ? "below 1 in 10<sup>" : "1 in 10<sup>") +
           Fixed(k, 0) + "</sup>.";
  }
  const double pv = std::pow(10.0, -*minus_log10);
  if (pv >= 0.5) {
    return std::string(lead) + Num(pv, 3) + ": such a score is ordinary without the watermark.";
  }
  return std::string(lead) + Num(pv, 3) + " (about 1 in " + Fixed(1 / pv, 0) +
         "): not rare without the watermark.";
}

std::string CorrectionWords(const Page& page) {
  if (page.kind == "trace") {
    return "corrected for the " + Show(Get(page.result, "copies_tested")) +
           " copies tested; shown for the best-matching copy (recipient " +
           Show(Get(page.headline, "recipient")) + ")";
  }
  std::string s = "corrected for the " + Show(Stat(page, "patches_tested")) +
                  " patches tested (best patch and Stouffer sum, Bonferroni over the two)";
  if (page.kind == "identify") {
    s += " and for the " + Show(Get(page.result, "assets_considered")) +
         " escrowed assets considered; shown for the best candidate, " +
         Show(Get(page.headline, "name"));
  }
  return s;
}

// ---------------------------------------------------------------- html pieces

void AppendRow(std::string* out, std::string_view label, const std::string& value_html) {
  *out += "<tr><th scope=\"row\">";
  *out += label;
  *out += "</th><td>" + value_html + "</td></tr>\n";
}

void AppendDef(std::string* out, std::string_view term, const std::string& html) {
  *out += "<dt>";
  *out += term;
  *out += "</dt><dd>" + html + "</dd>\n";
}

std::string Code(const std::string& html) { return "<code>" + html + "</code>"; }

void AppendTableHead(std::string* out, const char* cls, std::initializer_list<const char*> heads) {
  *out += std::string("<table class=\"") + cls + "\"><thead><tr>";
  for (const char* h : heads) *out += std::string("<th>") + h + "</th>";
  *out += "</tr></thead><tbody>\n";
}

void AppendCells(std::string* out, std::initializer_list<std::string> cells) {
  *out += "<tr>";
  for (const std::string& c : cells) *out += "<td>" + c + "</td>";
  *out += "</tr>\n";
}

constexpr std::string_view kStyle = R"(<style>
:root { color-scheme: light; }
* { box-sizing: border-box; }
body { margin: 0 auto; max-width: 1000px; padding: 16px 24px 40px; color: #1d232b; background: #fff;
  font: 15px/1.45 "DejaVu Sans", "Liberation Sans", Arial, sans-serif; }
h1 { font-size: 26px; margin: 0 0 10px; }
h2 { font-size: 19px; margin: 26px 0 8px; padding-bottom: 3px; border-bottom: 1px solid #c9ced6; }
.banner { padding: 10px 14px; font-weight: bold; border: 2px solid #9c1c1c; background: #fde8e8; color: #7a0f0f; }
.signed { padding: 6px 12px; border-left: 5px solid #2b6b3f; background: #eef6f0; }
.decision { font-size: 24px; font-weight: bold; margin: 14px 0 6px; padding: 12px 16px; }
.decision.present { background: #fbe9e7; border-left: 8px solid #b2182b; }
.decision.absent { background: #eef2f7; border-left: 8px solid #4a5a70; }
.meta, figcaption { font-size: 13px; color: #3b4452; }
.lead { font-size: 17px; font-weight: bold; }
.none { color: #5a6472; font-style: italic; }
figure { margin: 18px 0; }
figure svg { display: block; width: 100%; height: auto; }
svg text { font-family: "DejaVu Sans", Arial, sans-serif; fill: #1d232b; }
table { border-collapse: collapse; font-size: 13px; margin: 6px 0 12px; }
th, td { border: 1px solid #cfd4db; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #eef1f5; }
table.long td, table.matrix td { text-align: right; font-variant-numeric: tabular-nums; }
code { font-family: "DejaVu Sans Mono", "Liberation Mono", monospace; font-size: 12px; word-break: break-all; }
dl.stats { display: grid; grid-template-columns: 220px 1fr; gap: 5px 14px; }
dl.stats dt { font-weight: bold; }
dl.stats dd { margin: 0; }
@page { size: A4; margin: 14mm 12mm 16mm; }
@media print {
  body { max-width: none; padding: 0; font-size: 10.5pt; }
  * { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
  figure, table, dl.stats, .decision, .banner, .signed { break-inside: avoid; page-break-inside: avoid; }
  table.long { break-inside: auto; page-break-inside: auto; }
  tr { break-inside: avoid; page-break-inside: avoid; }
  thead { display: table-header-group; }
  h2 { break-after: avoid; page-break-after: avoid; }
}
</style>
)";

void AppendHead(const Page& page, std::string* out) {
  *out += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  *out += kStartMarker;
  *out += "\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n";
  *out += "<title>Watermark claim report " + Show(Get(page.claim, "id")) + "</title>\n";
  *out += kStyle;
  *out += "</head>\n<body>\n";
}

// ---- 1. header

void AppendSignatureLine(const Page& page, std::string* out) {
  if (!page.is_signed) {
    *out +=
        "<p class=\"banner\">UNSIGNED: made by pointmark-lab for a local check; not "
        "evidence</p>\n";
    return;
  }
  *out += "<p class=\"signed\">Signed by the server's evidence key version " +
          std::to_string(page.signature->key_version) + " (public key SHA-256 " +
          Code(Text(page.signature->public_key_sha256)) + ").</p>\n";
}

void AppendHeader(const Page& page, std::string* out) {
  *out += "<header id=\"summary\">\n<h1>Watermark claim report</h1>\n";
  AppendSignatureLine(page, out);
  *out += std::string("<p class=\"decision ") + (page.present ? "present" : "absent") + "\">" +
          DecisionSentence(page) + "</p>\n";
  if (std::string detail = DecisionDetail(page); !detail.empty()) {
    *out += "<p>" + detail + "</p>\n";
  }
  *out += "<p class=\"meta\">Claim " + Show(Get(page.claim, "id")) + " &middot; " +
          Text(page.kind) + " &middot; recorded " + Show(Get(page.claim, "created_at")) +
          " &middot; suspect " + Show(Get(Get(page.doc, "suspect"), "name")) + "</p>\n";
  *out += "</header>\n";
}

// ---- 2. statistics

// Compared in log10, which stays finite when p underflows.
std::string ThresholdWords(const Page& page, std::optional<double> p,
                           std::optional<double> log10p) {
  const std::optional<double> threshold = Double(Get(page.doc, "p_threshold"));
  if (!threshold.has_value()) return kNa;
  std::string s = "The claim says present when the p-value is at most " + Num(*threshold) + ".";
  if (!log10p.has_value() && p.has_value() && *p > 0) log10p = std::log10(*p);
  if (log10p.has_value() && *threshold > 0) {
    s += *log10p <= std::log10(*threshold) ? " Here it is" : " Here it is not";
    s += std::string("; the decision recorded is ") + (page.present ? "PRESENT." : "absent.");
  }
  return s;
}

void AppendStatistics(const Page& page, std::string* out) {
  const std::optional<double> p = Double(Stat(page, "p_value"));
  const std::optional<double> log10p = Double(Stat(page, "log10_p_value"));
  *out += "<section id=\"statistics\">\n<h2>The statistics in words</h2>\n";
  *out += "<p class=\"lead\">" + PValueMeaning(p, log10p) + "</p>\n<dl class=\"stats\">\n";
  AppendDef(out, "p-value",
            PValueText(p, log10p) +
                ": the probability that a cloud without this watermark scores at least this "
                "high, " +
                CorrectionWords(page) + ".");
  AppendDef(out, "Threshold", ThresholdWords(page, p, log10p));
  AppendDef(out, "Distribution-free bound",
            Show(Stat(page, "p_value_bound"), 4) +
                ": the same test with each normal tail replaced by Hoeffding's bound; it holds "
                "whatever the distribution of the scores.");
  const json* paper = Stat(page, "paper_rule_present");
  AppendDef(out, "C_hat (the paper's rule)",
            Show(Stat(page, "c_hat"), 4) +
                ": the best patch's share of watermark bits recovered; the paper calls a mark "
                "present above 0.75" +
                (paper != nullptr ? std::string(" (here: ") + Show(paper) + ")" : "") + ".");
  AppendDef(out, "Pooled bits (c_pooled)",
            Show(Stat(page, "c_pooled"), 4) +
                ": the share of bits recovered when the counters of all tested patches are "
                "summed.");
  AppendDef(out, "Patches tested", Show(Stat(page, "patches_tested")));
  AppendDef(out, "Combined Z (Stouffer)",
            Show(Stat(page, "combined_z"), 4) +
                ": the sum of the per-patch z-scores over the square root of their number; "
                "standard normal without the watermark.");
  *out += "</dl>\n</section>\n";
}

// ---- 3. pictures

struct Rgb {
  double r, g, b;
};

// A fixed diverging ramp over z in [-4, 12]: blue, white at 0, then red.
std::string RampColour(double z) {
  static constexpr std::array<std::pair<double, Rgb>, 5> kRamp = {{{-4, {33, 102, 172}},
                                                                   {0, {247, 247, 247}},
                                                                   {4, {244, 165, 130}},
                                                                   {8, {214, 96, 77}},
                                                                   {12, {178, 24, 43}}}};
  z = std::clamp(z, kRamp.front().first, kRamp.back().first);
  size_t i = 0;
  while (i + 2 < kRamp.size() && z > kRamp[i + 1].first) ++i;
  const auto& [z0, c0] = kRamp[i];
  const auto& [z1, c1] = kRamp[i + 1];
  const double t = (z - z0) / (z1 - z0);
  auto channel = [t](double a, double b) {
    return static_cast<unsigned>(std::lround(a + (b - a) * t));
  };
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s = "#";
  for (unsigned v : {channel(c0.r, c1.r), channel(c0.g, c1.g), channel(c0.b, c1.b)}) {
    s += kHex[v >> 4];
    s += kHex[v & 15];
  }
  return s;
}

constexpr int kZBinLow = -4, kZBinHigh = 12;  // one colour per integer z
constexpr const char* kNoPatchColour = "#4d4d4d";
constexpr const char* kOriginalColour = "#a9aeb5";
constexpr const char* kPanelColour = "#d8dce2";  // dark enough that z near 0 (white) shows

struct Projection {
  int h, v;   // the axes drawn to the right and downward/upward
  bool v_up;  // larger v higher on the page
  const char* title;
};
constexpr std::array<Projection, 3> kProjections = {{{0, 1, true, "front (x right, y up)"},
                                                     {2, 1, true, "side (z right, y up)"},
                                                     {0, 2, false, "top (x right, z down)"}}};
constexpr int kPanelSize = 300, kPanelGap = 20, kPanelTop = 22, kPanelPad = 6;

// Orthographic projection of the original's box into one square panel,
// one scale for both axes so shapes keep their proportions.
class PanelMap {
 public:
  PanelMap(const Views& views, const Projection& proj, int left) : proj_(proj) {
    lo_h_ = views.bbox_min[proj.h];
    lo_v_ = views.bbox_min[proj.v];
    hi_v_ = views.bbox_max[proj.v];
    const double ext_h = views.bbox_max[proj.h] - lo_h_;
    const double ext_v = hi_v_ - lo_v_;
    const double inner = kPanelSize - 2 * kPanelPad;
    const double big = std::max(ext_h, ext_v);
    scale_ = (big > 0 && std::isfinite(big)) ? inner / big : 0;
    // Centred; a box too large for doubles is drawn as one dot, not as NaN.
    auto margin = [&](double ext) {
      const double used = std::max(ext, 0.0) * scale_;
      return std::isfinite(used) ? (inner - used) / 2 : inner / 2;
    };
    x0_ = left + kPanelPad + margin(ext_h);
    y0_ = kPanelTop + kPanelPad + margin(ext_v);
    left_ = left;
  }
  // Whole pixels: dots of two pixels need no finer placement.
  std::pair<int, int> operator()(const std::array<float, 3>& p) const {
    const double x = x0_ + (p[proj_.h] - lo_h_) * scale_;
    const double y =
        proj_.v_up ? y0_ + (hi_v_ - p[proj_.v]) * scale_ : y0_ + (p[proj_.v] - lo_v_) * scale_;
    return {Pixel(x, left_), Pixel(y, kPanelTop)};
  }

 private:
  // Inside the panel whatever the input (NaN included).
  static int Pixel(double v, int lo) {
    if (!(v >= lo)) v = lo;
    v = std::min(v, static_cast<double>(lo + kPanelSize));
    return static_cast<int>(std::lround(v));
  }

  Projection proj_;
  double lo_h_ = 0, lo_v_ = 0, hi_v_ = 0, scale_ = 1, x0_ = 0, y0_ = 0;
  int left_ = 0;
};

// Zero-length round-capped segments: one dot per distinct pixel, in input order.
class DotPath {
 public:
  void Add(std::pair<int, int> px) {
    if (!seen_.emplace(px.first, px.second).second) return;
    d_ += "M" + std::to_string(px.first) + " " + std::to_string(px.second) + "h0";
  }
  void AppendTo(std::string* out, const std::string& colour, const char* width) const {
    if (d_.empty()) return;
    *out += "<path fill=\"none\" stroke=\"" + colour + "\" stroke-width=\"" + width +
            "\" stroke-linecap=\"round\" d=\"" + d_ + "\"/>\n";
  }

 private:
  std::set<std::pair<int, int>> seen_;
  std::string d_;
};

int EvidenceBin(const std::optional<float>& z) {
  if (!z.has_value()) return kZBinLow - 1;  // no tested patch
  return std::clamp(static_cast<int>(std::lround(*z)), kZBinLow, kZBinHigh);
}

void AppendPanel(const Views& views, const std::vector<size_t>& original,
                 const std::vector<size_t>& suspect, size_t panel, std::string* out) {
  const int left = static_cast<int>(panel) * (kPanelSize + kPanelGap);
  const PanelMap map(views, kProjections[panel], left);
  *out += SvgText(left, 15, 13, "start", kProjections[panel].title);
  *out += SvgRect(left, kPanelTop, kPanelSize, kPanelSize,
                  std::string("fill=\"") + kPanelColour + "\"");
  DotPath grey;
  for (size_t i : original) grey.Add(map(views.original[i]));
  grey.AppendTo(out, kOriginalColour, "1.8");
  // Weak evidence first, so the strongest is drawn on top.
  for (int bin = kZBinLow - 1; bin <= kZBinHigh; ++bin) {
    DotPath dots;
    for (size_t i : suspect) {
      if (EvidenceBin(views.suspect_evidence[i]) == bin) dots.Add(map(views.suspect[i]));
    }
    dots.AppendTo(out, bin < kZBinLow ? kNoPatchColour : RampColour(bin), "2.4");
  }
}

void AppendSwatch(double x, int top, const std::string& colour, std::string_view label,
                  std::string* out) {
  *out += SvgRect(x, top, 16, 16, "fill=\"" + colour + "\"");
  *out += SvgText(x + 22, top + 13, 12, "start", label);
}

void AppendViewsLegend(int top, std::string* out) {
  *out += SvgText(0, top + 13, 12, "start", "suspect points by their patch&#39;s z-score:");
  const int x0 = 262, w = 16;
  for (int z = kZBinLow; z <= kZBinHigh; ++z) {
    const int x = x0 + (z - kZBinLow) * w;
    *out += SvgRect(x, top, w, 16,
                    "fill=\"" + RampColour(z) + "\" stroke=\"#8a9099\" stroke-width=\"0.5\"");
    if (z % 4 == 0) *out += SvgText(x + w / 2.0, top + 30, 11, "middle", std::to_string(z));
  }
  const int x1 = x0 + (kZBinHigh - kZBinLow + 1) * w + 24;
  AppendSwatch(x1, top, kNoPatchColour, "in no tested patch", out);
  AppendSwatch(x1 + 150, top, kOriginalColour, "original (underneath)", out);
}

std::string RegistrationName(const Page& page) {
  const json* v = Get(page.report, "registration");
  return Show(v != nullptr ? v : Get(page.result, "registration"));
}

void AppendViewsFigure(const Page& page, std::string* out) {
  *out += "<figure id=\"fig-views\">\n<h2>The suspect over the original</h2>\n";
  if (!page.views.has_value()) {
    *out +=
        "<p class=\"none\">No picture is available: this claim's payload holds no point "
        "samples.</p>\n</figure>\n";
    return;
  }
  const Views& views = *page.views;
  const std::vector<size_t> original = SampleIndices(views.original.size(), kMaxViewPoints);
  const std::vector<size_t> suspect = SampleIndices(views.suspect.size(), kMaxViewPoints);
  const int width = 3 * kPanelSize + 2 * kPanelGap;
  const int legend_top = kPanelTop + kPanelSize + 14;
  const int height = legend_top + 36;
  *out += SvgOpen(width, height, "the registered suspect over the original, three views");
  for (size_t panel = 0; panel < kProjections.size(); ++panel) {
    AppendPanel(views, original, suspect, panel, out);
  }
  AppendViewsLegend(legend_top, out);
  *out +=
      "</svg>\n<figcaption>Orthographic views fitted to the original's bounding box. The "
      "suspect, registered into the original's frame (" +
      RegistrationName(page) + "), is drawn over the original: " + std::to_string(suspect.size()) +
      " of " + std::to_string(views.suspect.size()) + " sampled suspect points and " +
      std::to_string(original.size()) + " of " + std::to_string(views.original.size()) +
      " sampled original points shown.</figcaption>\n</figure>\n";
}

// ---- 4. per-patch chart and tables

std::vector<const json*> SortedPatches(const json* report) {
  std::vector<const json*> patches = Elements(Get(report, "patches"));
  auto key = [](const json* p) {
    return Int(Get(p, "index")).value_or(std::numeric_limits<int64_t>::max());
  };
  std::stable_sort(patches.begin(), patches.end(),
                   [&](const json* a, const json* b) { return key(a) < key(b); });
  return patches;
}

// 1, 2 or 5 times a power of ten, giving at most about `ticks` steps over `span`.
double NiceStep(double span, int ticks) {
  const double raw = span / ticks;
  const double base = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * base >= raw) return m * base;
  }
  return 10 * base;
}

struct Axis {
  double lo, hi;       // data range
  double top, bottom;  // pixels (top is the larger value)
  double Y(double v) const {
    return bottom - (std::clamp(v, lo, hi) - lo) / (hi - lo) * (bottom - top);
  }
};

constexpr int kChartWidth = 940, kChartLeft = 52, kChartRight = 930;

void AppendYTicks(const Axis& axis, double step, std::string* out) {
  const double first = std::ceil(axis.lo / step - 1e-9) * step;
  for (int i = 0; first + i * step <= axis.hi + 1e-9; ++i) {
    const double v = first + i * step;
    *out += SvgLine(kChartLeft, axis.Y(v), kChartRight, axis.Y(v), "stroke=\"#dde1e6\"");
    *out += SvgText(kChartLeft - 6, axis.Y(v) + 4, 11, "end", Num(v, 3));
  }
}

void AppendPatchLabels(const std::vector<const json*>& patches, double slot, int y,
                       std::string* out) {
  const size_t every = std::max<size_t>(1, (patches.size() + 19) / 20);
  for (size_t k = 0; k < patches.size(); k += every) {
    *out += SvgText(kChartLeft + (k + 0.5) * slot, y, 10, "middle", Show(Get(patches[k], "index")));
  }
}

void AppendCoverageBars(const std::vector<const json*>& patches, const Axis& axis, double slot,
                        std::string* out) {
  *out += "<g fill=\"#7a869a\">\n";
  for (size_t k = 0; k < patches.size(); ++k) {
    const double c = Double(Get(patches[k], "coverage")).value_or(0);
    const double y = axis.Y(c);
    *out += SvgRect(kChartLeft + (k + 0.1) * slot, y, slot * 0.8, axis.bottom - y);
  }
  *out += "</g>\n";
}

// z bars, their opacity the patch's coverage (a thinly covered patch says less).
void AppendZBars(const std::vector<const json*>& patches, const Axis& axis, double slot,
                 std::string* out) {
  const double zero = axis.Y(0);
  *out += "<g fill=\"#34568b\">\n";
  for (size_t k = 0; k < patches.size(); ++k) {
    const std::optional<double> z = Double(Get(patches[k], "z_score"));
    if (!z.has_value()) continue;
    const double coverage = std::clamp(Double(Get(patches[k], "coverage")).value_or(1), 0.0, 1.0);
    const double y = axis.Y(*z);
    *out += SvgRect(kChartLeft + (k + 0.1) * slot, std::min(y, zero), slot * 0.8,
                    std::max(std::abs(y - zero), 0.5),
                    "fill-opacity=\"" + Fixed(0.3 + 0.7 * coverage, 2) + "\"");
    if (*z > axis.hi) {  // clipped: say so with a mark above the bar
      *out += SvgText(kChartLeft + (k + 0.5) * slot, axis.top - 3, 10, "middle", "&#9650;");
    }
  }
  *out += "</g>\n" + SvgLine(kChartLeft, zero, kChartRight, zero, "stroke=\"#1d232b\"");
}

Axis ZAxis(const std::vector<const json*>& patches) {
  double lo = -3, hi = 6;
  for (const json* p : patches) {
    if (std::optional<double> z = Double(Get(p, "z_score"))) {
      lo = std::min(lo, std::floor(*z));
      hi = std::max(hi, std::ceil(*z));
    }
  }
  // One outlier must not flatten every other bar; clipped bars are marked.
  return Axis{std::max(lo, -10.0), std::min(hi, 24.0), 26, 196};
}

void AppendPatchChartSvg(const std::vector<const json*>& patches, bool with_z, std::string* out) {
  const double slot = static_cast<double>(kChartRight - kChartLeft) / patches.size();
  const Axis coverage = with_z ? Axis{0, 1, 214, 254} : Axis{0, 1, 26, 196};
  const int height = with_z ? 290 : 232;
  *out += SvgOpen(kChartWidth, height, "per-patch chart");
  if (with_z) {
    const Axis z = ZAxis(patches);
    AppendYTicks(z, NiceStep(z.hi - z.lo, 6), out);
    AppendZBars(patches, z, slot, out);
    *out += SvgText(4, 16, 12, "start", "z-score");
    *out += SvgText(4, coverage.top - 2, 12, "start", "coverage (0 to 1)");
  } else {
    AppendYTicks(coverage, 0.25, out);
    *out += SvgText(4, 16, 12, "start", "coverage");
  }
  AppendCoverageBars(patches, coverage, slot, out);
  AppendPatchLabels(patches, slot, height - 8, out);
  *out += "</svg>\n";
}

void AppendPatchesFigure(const Page& page, std::string* out) {
  const std::vector<const json*> patches = SortedPatches(page.report);
  *out += "<figure id=\"fig-patches\">\n<h2>Per patch</h2>\n";
  if (patches.empty()) {
    *out += "<p class=\"none\">No per-patch detail in this claim.</p>\n</figure>\n";
    return;
  }
  AppendPatchChartSvg(patches, page.patch_z, out);
  if (page.patch_z) {
    *out +=
        "<figcaption>Each bar is one patch of the original (by index): its z-score for the "
        "key, darker where more of the patch was covered by the suspect; below, the coverage. "
        "Without the watermark each z is standard normal.";
    if (page.kind == "identify") *out += " Shown for the best candidate.";
  } else {
    *out +=
        "<figcaption>A trace measures the suspect once and tests every copy's key on that "
        "measurement: the share of each patch of the original the suspect covers.";
  }
  *out += " " + std::to_string(patches.size()) + " patches.</figcaption>\n</figure>\n";
}

void AppendPatchTable(const Page& page, std::string* out) {
  const std::vector<const json*> patches = SortedPatches(page.report);
  if (patches.empty()) return;
  if (!page.patch_z) {
    AppendTableHead(out, "long", {"patch", "points", "coverage", "missing"});
    for (const json* p : patches) {
      AppendCells(out, {Show(Get(p, "index")), Show(Get(p, "points")), Show(Get(p, "coverage"), 4),
                        Show(Get(p, "missing"))});
    }
  } else {
    AppendTableHead(out, "long",
                    {"patch", "points", "coverage", "missing", "correlation", "erasures", "z-score",
                     "p-value"});
    for (const json* p : patches) {
      AppendCells(
          out, {Show(Get(p, "index")), Show(Get(p, "points")), Show(Get(p, "coverage"), 4),
                Show(Get(p, "missing")), Show(Get(p, "correlation"), 4), Show(Get(p, "erasures")),
                Show(Get(p, "z_score"), 4), Show(Get(p, "p_value"), 4)});
    }
  }
  *out += "</tbody></table>\n";
}

void AppendCopiesTable(const Page& page, std::string* out) {
  *out += "<h3>The copies tested</h3>\n";
  const std::vector<const json*> copies = Elements(Get(page.result, "copies"));
  if (copies.empty()) {
    *out += "<p class=\"none\">No copies in this claim.</p>\n";
    return;
  }
  AppendTableHead(
      out, "", {"recipient", "name", "decision", "p-value", "log10 p", "C_hat", "tested", "note"});
  for (const json* c : copies) {
    AppendCells(out, {Show(Get(c, "recipient")), Show(Get(c, "name")), Show(Get(c, "decision")),
                      Show(Get(c, "p_value"), 4), Show(Get(c, "log10_p_value"), 4),
                      Show(Get(c, "c_hat"), 4), Show(Get(c, "tested")), Text(Str(Get(c, "note")))});
  }
  *out += "</tbody></table>\n";
}

void AppendCandidatesTable(const Page& page, std::string* out) {
  *out += "<h3>The candidates</h3>\n";
  const std::vector<const json*> candidates = Elements(Get(page.result, "candidates"));
  if (candidates.empty()) {
    *out += "<p class=\"none\">No escrowed asset was close enough in shape to test.</p>\n";
    return;
  }
  AppendTableHead(out, "",
                  {"rank", "name", "asset", "decision", "p-value", "log10 p", "tested", "note"});
  for (const json* c : candidates) {
    AppendCells(
        out, {Show(Get(c, "rank")), Show(Get(c, "name")), Show(Get(c, "asset_id")),
              Show(Get(c, "decision")), Show(Get(c, "p_value"), 4),
              Show(Get(c, "log10_p_value"), 4), Show(Get(c, "tested")), Text(Str(Get(c, "note")))});
  }
  *out += "</tbody></table>\n";
}

void AppendDetailTables(const Page& page, std::string* out) {
  *out += "<section id=\"detail\">\n";
  if (page.kind == "trace") AppendCopiesTable(page, out);
  if (page.kind == "identify") AppendCandidatesTable(page, out);
  if (!SortedPatches(page.report).empty()) {
    *out += page.kind == "identify" ? "<h3>The patches, for the best candidate</h3>\n"
                                    : "<h3>The patches</h3>\n";
    AppendPatchTable(page, out);
  }
  *out += "</section>\n";
}

// ---- 5. null distribution

constexpr double kNullLo = -5, kNullHi = 10, kBinWidth = 0.5;

double NormalDensity(double z) { return std::exp(-z * z / 2) / std::sqrt(2 * std::numbers::pi); }

struct NullChart {
  Axis y;
  double X(double z) const {
    return kChartLeft + (std::clamp(z, kNullLo, kNullHi) - kNullLo) / (kNullHi - kNullLo) *
                            (kChartRight - kChartLeft);
  }
};

// Bin counts as densities; values beyond the axis go to its edge bins.
std::vector<double> Histogram(const std::vector<double>& zs, size_t* beyond) {
  const size_t bins = static_cast<size_t>((kNullHi - kNullLo) / kBinWidth);
  std::vector<double> density(bins, 0);
  *beyond = 0;
  for (double z : zs) {
    if (z < kNullLo || z > kNullHi) ++*beyond;
    const double at = std::floor((std::clamp(z, kNullLo, kNullHi) - kNullLo) / kBinWidth);
    density[std::min(bins - 1, static_cast<size_t>(at))] += 1;
  }
  for (double& d : density) d /= zs.size() * kBinWidth;
  return density;
}

void AppendNullAxes(const NullChart& chart, std::string* out) {
  AppendYTicks(chart.y, NiceStep(chart.y.hi - chart.y.lo, 5), out);
  for (double z = kNullLo; z <= kNullHi; z += 1) {
    *out += SvgText(chart.X(z), chart.y.bottom + 16, 11, "middle", Num(z, 3));
  }
  *out += SvgText(kChartRight, chart.y.bottom + 32, 12, "end", "z");
  *out += SvgText(4, 14, 12, "start", "density");
}

void AppendNullCurve(const NullChart& chart, std::string* out) {
  std::string points;
  for (int i = 0; i <= 150; ++i) {
    const double z = kNullLo + (kNullHi - kNullLo) * i / 150;
    if (!points.empty()) points += ' ';
    points += Px(chart.X(z)) + "," + Px(chart.y.Y(NormalDensity(z)));
  }
  *out +=
      "<polyline fill=\"none\" stroke=\"#1d232b\" stroke-width=\"2\" points=\"" + points + "\"/>\n";
}

void AppendCombinedZLine(const NullChart& chart, double z, std::string* out) {
  const bool off = z < kNullLo || z > kNullHi;
  const double x = chart.X(z);  // clipped to the axis
  *out += SvgLine(x, chart.y.top - 4, x, chart.y.bottom,
                  std::string("stroke=\"#b2182b\" stroke-width=\"2.5\"") +
                      (off ? " stroke-dasharray=\"6 4\"" : ""));
  const bool right_half = x > (kChartLeft + kChartRight) / 2.0;
  *out += SvgText(x + (right_half ? -6 : 6), chart.y.top + 10, 13, right_half ? "end" : "start",
                  "Z = " + Fixed(z, 1) + (off ? " (off scale)" : ""), "font-weight=\"bold\"");
}

std::string NullCaption(const Page& page, size_t observed, size_t beyond,
                        std::optional<double> combined) {
  std::string s =
      "Without the watermark (the null hypothesis) each patch's z-score follows the standard "
      "normal curve drawn in black, and so does their Stouffer combination Z. ";
  if (!page.patch_z) return s + "A trace's measurement holds no key's z-scores, so none are drawn.";
  if (observed == 0) {
    s += "The report gives no per-patch z-scores (n/a)";
  } else {
    s += "The bars are the " + std::to_string(observed) + " observed per-patch z-scores";
  }
  if (beyond > 0)
    s += " (" + std::to_string(beyond) + " beyond the axis, counted in its edge bins)";
  s += combined.has_value() ? "; the red line is the observed Z = " + Fixed(*combined, 2) + "."
                            : "; no combined Z is given (n/a).";
  return s;
}

void AppendHistogram(const NullChart& chart, const std::vector<double>& density, std::string* out) {
  *out += "<g fill=\"#9db4d3\" stroke=\"#5d7aa3\" stroke-width=\"0.6\">\n";
  for (size_t b = 0; b < density.size(); ++b) {
    if (density[b] == 0) continue;
    const double x = chart.X(kNullLo + b * kBinWidth);
    const double y = chart.y.Y(density[b]);
    *out += SvgRect(x, y, chart.X(kNullLo + (b + 1) * kBinWidth) - x, chart.y.bottom - y);
  }
  *out += "</g>\n";
}

void AppendNullFigure(const Page& page, std::string* out) {
  std::vector<double> zs;
  if (page.patch_z) {
    for (const json* p : SortedPatches(page.report)) {
      if (std::optional<double> z = Double(Get(p, "z_score"))) zs.push_back(*z);
    }
  }
  size_t beyond = 0;
  const std::vector<double> density = zs.empty() ? std::vector<double>() : Histogram(zs, &beyond);
  double peak = 0.45;  // the normal density's 0.399, with room
  for (double d : density) peak = std::max(peak, d * 1.08);
  const NullChart chart{Axis{0, peak, 30, 250}};
  *out += "<figure id=\"fig-null\">\n<h2>Against chance</h2>\n";
  *out += SvgOpen(kChartWidth, 290, "null distribution");
  AppendNullAxes(chart, out);
  AppendHistogram(chart, density, out);
  AppendNullCurve(chart, out);
  const std::optional<double> combined =
      page.patch_z ? Double(Get(page.report, "combined_z")) : std::nullopt;
  if (combined.has_value()) AppendCombinedZLine(chart, *combined, out);
  *out += "</svg>\n<figcaption>" + NullCaption(page, zs.size(), beyond, combined) +
          "</figcaption>\n</figure>\n";
}

// ---- 6. what was compared

void AppendMatrix(const json* report, std::string* out) {
  const std::vector<const json*> linear = Elements(Get(report, "registration_linear"));
  const std::vector<const json*> shift = Elements(Get(report, "registration_translation"));
  if (linear.size() != 9 || shift.size() != 3) return;
  *out += "<h3>The registration: suspect point &rarr; original frame, x' = A x + t</h3>\n";
  *out +=
      "<table class=\"matrix\"><thead><tr><th colspan=\"3\">A</th><th>t</th></tr></thead>"
      "<tbody>\n";
  for (size_t i = 0; i < 3; ++i) {
    AppendCells(out, {Show(linear[3 * i], 6), Show(linear[3 * i + 1], 6),
                      Show(linear[3 * i + 2], 6), Show(shift[i], 6)});
  }
  *out += "</tbody></table>\n";
}

std::string AuditText(const json* audit) {
  if (audit == nullptr) return kNa;
  return "seq " + Show(Get(audit, "seq")) + ", hash " + Code(Show(Get(audit, "hash")));
}

std::string EvidenceKeyText(const json* key) {
  if (key == nullptr) return kNa;
  return "version " + Show(Get(key, "version")) + ", public key SHA-256 " +
         Code(Show(Get(key, "public_key_sha256")));
}

std::string NotesText(const json* notes) {
  std::string s;
  for (const json* n : Elements(notes)) {
    if (!s.empty()) s += "; ";
    s += Show(n);
  }
  return s.empty() ? kNa : s;
}

void AppendClaimRows(const Page& page, std::string* out) {
  const json* claim = page.claim;
  AppendRow(out, "Claim id", Show(Get(claim, "id")));
  AppendRow(out, "Kind", Show(Get(claim, "kind")));
  AppendRow(out, "Recorded at", Show(Get(claim, "created_at")));
  AppendRow(out, "Caller (token id)", Show(Get(claim, "caller")));
  AppendRow(out, "Issuer", Show(Get(claim, "issuer")));
  AppendRow(out, "Audit entry", AuditText(Get(claim, "audit")));
  AppendRow(out, "Evidence key", EvidenceKeyText(Get(claim, "evidence_key")));
}

void AppendAssetRows(const Page& page, std::string* out) {
  const json* asset = page.asset;
  AppendRow(out, "Asset id", Show(Get(asset, "id")));
  AppendRow(out, "Asset name", Show(Get(asset, "name")));
  AppendRow(out, "Recipient", Show(Get(asset, "recipient")));
  AppendRow(out, "Original SHA-256", Code(Show(Get(asset, "original_sha256"))));
  AppendRow(out, "Marked SHA-256", Code(Show(Get(asset, "marked_sha256"))));
  AppendRow(out, "Original points", Show(Get(asset, "original_points")));
  AppendRow(out, "Key name", Show(Get(asset, "key_name")));
  AppendRow(out, "Key version", Show(Get(asset, "key_version")));
  const json* params = Get(asset, "params");
  if (params == nullptr || !params->is_object() || params->empty()) {
    AppendRow(out, "Watermark parameters", kNa);
    return;
  }
  for (const auto& [name, value] : params->items()) {  // std::map: sorted
    AppendRow(out, "Parameter " + Text(name), Show(value.is_null() ? nullptr : &value));
  }
}

void AppendSuspectRows(const Page& page, std::string* out) {
  const json* suspect = Get(page.doc, "suspect");
  AppendRow(out, "Suspect name", Show(Get(suspect, "name")));
  AppendRow(out, "Suspect SHA-256", Code(Show(Get(suspect, "sha256"))));
  AppendRow(out, "Suspect points", Show(Get(suspect, "points")));
  AppendRow(out, "Registration method", RegistrationName(page));
  const json* rms = Get(page.report, "registration_rms");
  AppendRow(out, "Registration RMS",
            Show(rms != nullptr ? rms : Get(page.result, "registration_rms"), 6));
  AppendRow(out, "Registration note", Show(Get(page.report, "registration_note")));
  AppendRow(out, "Notes", NotesText(Get(page.result, "notes")));
  AppendRow(out, "p-value threshold", Show(Get(page.doc, "p_threshold"), 4));
}

void AppendCompared(const Page& page, std::string* out) {
  *out += "<section id=\"compared\">\n<h2>What was compared</h2>\n<table class=\"facts\">\n";
  AppendClaimRows(page, out);
  AppendAssetRows(page, out);
  AppendSuspectRows(page, out);
  *out += "</table>\n";
  AppendMatrix(page.report, out);
  *out += "</section>\n";
}

// ---- 7. how to check, and the embedded payload

std::string SignatureJson(const ReportSignature& sig) {
  return json{{"algorithm", sig.algorithm},
              {"key_version", sig.key_version},
              {"public_key_sha256", sig.public_key_sha256},
              {"signature", sig.signature_base64}}
      .dump(-1, ' ', false, json::error_handler_t::replace);
}

void AppendHowToCheck(const Page& page, std::string_view payload, std::string* out) {
  *out += "<section id=\"check\">\n<h2>Checking this report</h2>\n";
  *out += "<p>The page embeds the claim payload it was rendered from (" +
          std::to_string(payload.size()) +
          " bytes of canonical JSON) and, when signed, the server's signature over it. Anyone "
          "holding the server's evidence public key can check offline that the signature is "
          "valid and that this page is exactly what the payload renders to:</p>\n<p>" +
          Code("pointmark claims check FILE.html --public-key PUB.pem") + "</p>\n";
  if (!page.signature.has_value()) {
    *out += "<p class=\"none\">This report carries no signature.</p>\n</section>\n";
    return;
  }
  const ReportSignature& sig = *page.signature;
  *out += "<table class=\"facts\">\n";
  AppendRow(out, "Algorithm", Text(sig.algorithm));
  AppendRow(out, "Evidence key version", std::to_string(sig.key_version));
  AppendRow(out, "Public key SHA-256", Code(Text(sig.public_key_sha256)));
  AppendRow(out, "Signature (base64)", Code(Text(sig.signature_base64)));
  *out += "</table>\n</section>\n";
}

void AppendEmbedded(std::string_view payload, const std::optional<ReportSignature>& signature,
                    std::string* out) {
  // A non-JavaScript type is never run; base64 cannot contain "</script".
  *out += kPayloadOpen;
  *out += Base64Encode(payload);
  *out += kScriptClose;
  *out += "\n";
  if (signature.has_value()) {
    *out += kSignatureOpen;
    *out += Base64Encode(SignatureJson(*signature));
    *out += kScriptClose;
    *out += "\n";
  }
}

// The text between `open` (at `at`) and the next "</script>".
std::optional<std::string_view> ElementText(std::string_view html, size_t at,
                                            std::string_view open) {
  const size_t begin = at + open.size();
  const size_t end = html.find(kScriptClose, begin);
  if (end == std::string_view::npos) return std::nullopt;
  return html.substr(begin, end - begin);
}

Result<ReportSignature> ParseSignatureBlock(std::string_view base64) {
  const std::string bad = "not a pointmark claim report: the signature block is malformed";
  Result<std::string> raw = Base64Decode(base64);
  if (!raw.ok()) return InvalidArgument(bad + " (" + raw.status().message() + ")");
  const json doc = json::parse(*raw, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return InvalidArgument(bad);
  ReportSignature sig;
  for (const char* key : {"algorithm", "public_key_sha256", "signature"}) {
    if (!doc.contains(key) || !doc[key].is_string()) {
      return InvalidArgument(bad + " (" + key + " must be a string)");
    }
  }
  if (!doc.contains("key_version") || !doc["key_version"].is_number_integer()) {
    return InvalidArgument(bad + " (key_version must be an integer)");
  }
  sig.algorithm = doc["algorithm"].get<std::string>();
  sig.key_version = doc["key_version"].get<int64_t>();
  sig.public_key_sha256 = doc["public_key_sha256"].get<std::string>();
  sig.signature_base64 = doc["signature"].get<std::string>();
  return sig;
}

}  // namespace

Result<std::string> RenderReportHtml(std::string_view payload_canonical,
                                     const std::optional<ReportSignature>& signature) {
  PM_ASSIGN_OR_RETURN(const json doc, ParsePayload(payload_canonical));
  PM_RETURN_IF_ERROR(CheckPayload(doc));
  PM_ASSIGN_OR_RETURN(const Page page, MakePage(doc, signature));
  std::string out;
  out.reserve(64 * 1024 + payload_canonical.size() * 2);
  AppendHead(page, &out);
  AppendHeader(page, &out);
  AppendStatistics(page, &out);
  AppendViewsFigure(page, &out);
  AppendPatchesFigure(page, &out);
  AppendDetailTables(page, &out);
  AppendNullFigure(page, &out);
  AppendCompared(page, &out);
  AppendHowToCheck(page, payload_canonical, &out);
  AppendEmbedded(payload_canonical, signature, &out);
  out += "</body>\n</html>\n";
  out += kEndMarker;
  out += "\n";
  return out;
}

Result<EmbeddedReport> ExtractReport(std::string_view html) {
  const size_t start = html.find(kStartMarker);
  const size_t payload_at = html.find(kPayloadOpen);
  if (start == std::string_view::npos && payload_at == std::string_view::npos) {
    return InvalidArgument("not a pointmark claim report (no embedded claim payload)");
  }
  const size_t end = html.rfind(kEndMarker);
  if (end == std::string_view::npos || (payload_at != std::string_view::npos && end < payload_at)) {
    return InvalidArgument(
        "not a pointmark claim report: the file was cut short (its closing marker is missing)");
  }
  if (payload_at == std::string_view::npos) {
    return InvalidArgument("not a pointmark claim report: no embedded claim payload");
  }
  const std::optional<std::string_view> payload_text = ElementText(html, payload_at, kPayloadOpen);
  if (!payload_text.has_value()) {
    return InvalidArgument("not a pointmark claim report: the embedded payload is cut short");
  }
  Result<std::string> payload = Base64Decode(*payload_text);
  if (!payload.ok()) {
    return InvalidArgument("not a pointmark claim report: the embedded payload is not base64 (" +
                           payload.status().message() + ")");
  }
  EmbeddedReport out;
  out.payload = std::move(payload).value();
  const size_t sig_at = html.find(kSignatureOpen, payload_at);
  if (sig_at != std::string_view::npos) {
    const std::optional<std::string_view> sig_text = ElementText(html, sig_at, kSignatureOpen);
    if (!sig_text.has_value()) {
      return InvalidArgument("not a pointmark claim report: the signature block is cut short");
    }
    PM_ASSIGN_OR_RETURN(out.signature, ParseSignatureBlock(*sig_text));
  }
  return out;
}

}  // namespace pointmark::evidence
