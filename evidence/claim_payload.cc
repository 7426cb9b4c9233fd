#include "evidence/claim_payload.h"

#include <cinttypes>
#include <cstdio>
#include <ctime>

namespace pointmark::evidence {
namespace {

using nlohmann::json;

// kInvalidArgument unless doc[key] exists and `ok(value)`.
template <typename Pred>
Status Require(const json& doc, const char* where, const char* key, Pred ok, const char* kind) {
  auto it = doc.find(key);
  if (it == doc.end()) return InvalidArgument(std::string(where) + key + " is missing");
  if (!ok(*it)) return InvalidArgument(std::string(where) + key + " must be " + kind);
  return Status::Ok();
}

bool IsObjectOrNull(const json& v) { return v.is_object() || v.is_null(); }

}  // namespace

std::string CanonicalJson(const json& doc) {
  // nlohmann keeps object keys sorted (std::map) and prints doubles in their
  // shortest round-trip form; `replace` keeps invalid UTF-8 from throwing.
  return doc.dump(-1, ' ', false, json::error_handler_t::replace);
}

Result<json> ParsePayload(std::string_view canonical) {
  json doc = json::parse(canonical, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return InvalidArgument("claim payload: not a JSON object");
  }
  const char* top = "claim payload: ";
  PM_RETURN_IF_ERROR(Require(
      doc, top, "format", [](const json& v) { return v.is_string(); }, "a string"));
  if (doc["format"] != std::string(kClaimFormat)) {
    return InvalidArgument("claim payload: format is '" + doc["format"].get<std::string>() +
                           "', expected '" + std::string(kClaimFormat) + "'");
  }
  PM_RETURN_IF_ERROR(Require(
      doc, top, "signed", [](const json& v) { return v.is_boolean(); }, "a boolean"));
  PM_RETURN_IF_ERROR(Require(
      doc, top, "claim", [](const json& v) { return v.is_object(); }, "an object"));
  PM_RETURN_IF_ERROR(Require(
      doc, top, "decision", [](const json& v) { return v == "present" || v == "absent"; },
      "\"present\" or \"absent\""));
  PM_RETURN_IF_ERROR(Require(doc, top, "asset", IsObjectOrNull, "an object or null"));
  PM_RETURN_IF_ERROR(Require(
      doc, top, "suspect", [](const json& v) { return v.is_object(); }, "an object"));
  PM_RETURN_IF_ERROR(Require(
      doc, top, "result", [](const json& v) { return v.is_object(); }, "an object"));
  PM_RETURN_IF_ERROR(Require(doc, top, "views", IsObjectOrNull, "an object or null"));
  const json& claim = doc["claim"];
  const char* in_claim = "claim payload: claim.";
  for (const char* key : {"id", "created_at", "caller", "issuer"}) {
    PM_RETURN_IF_ERROR(Require(
        claim, in_claim, key, [](const json& v) { return v.is_string(); }, "a string"));
  }
  PM_RETURN_IF_ERROR(Require(
      claim, in_claim, "kind",
      [](const json& v) { return v == "verify" || v == "identify" || v == "trace"; },
      "\"verify\", \"identify\" or \"trace\""));
  PM_RETURN_IF_ERROR(Require(claim, in_claim, "audit", IsObjectOrNull, "an object or null"));
  return doc;
}

std::string Rfc3339Micros(int64_t unix_us) {
  int64_t seconds = unix_us / 1'000'000;
  int64_t micros = unix_us % 1'000'000;
  if (micros < 0) {
    micros += 1'000'000;
    --seconds;
  }
  const std::time_t t = static_cast<std::time_t>(seconds);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%06" PRId64 "Z", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, micros);
  return buf;
}

}  // namespace pointmark::evidence
