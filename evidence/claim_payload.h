// The claim payload: the one JSON document a report shows and a signature
// covers (docs/evidence.md, "payload"). Built by the server when it records a
// claim (and by the lab for an unsigned local verify), signed, stored, and
// embedded in the report.
//
//   {"format": "pointmark.claim.v1",
//    "signed": bool,                       false for the lab's reports
//    "claim": {"id", "kind": "verify"|"identify"|"trace", "created_at"
//              (RFC 3339 UTC, microseconds), "caller" (token id, "" in the lab),
//              "issuer" ("pointmark-server" | "pointmark-lab"),
//              "audit": {"seq", "hash"} | null,
//              "evidence_key": {"version", "public_key_sha256"} | null (unsigned)},
//    "decision": "present"|"absent",
//    "p_threshold": number,
//    "asset": {"id", "name", "recipient", "original_sha256", "marked_sha256",
//              "original_points", "key_name", "key_version",
//              "params": ParamsToJson} | null (identify found none),
//    "suspect": {"name", "sha256", "points"},
//    "result": the claim's report JSON: VerifyReportToJson for "verify";
//              the Trace or Identify report (their "kind" says which),
//    "views": EncodeViews (views.h) | null}
//
// Thread-safe (pure functions).
#pragma once

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace pointmark::evidence {

inline constexpr std::string_view kClaimFormat = "pointmark.claim.v1";

// The bytes that are signed: compact, keys sorted (nlohmann's object order),
// UTF-8, non-finite numbers as null, doubles in their shortest round-trip form.
std::string CanonicalJson(const nlohmann::json& doc);

// Parses `canonical` and checks the envelope: an object with "format" equal to
// kClaimFormat and the keys above of the right JSON types. kInvalidArgument
// naming the key otherwise.
Result<nlohmann::json> ParsePayload(std::string_view canonical);

// "2026-12-18T14:20:00.123456Z" for microseconds since the Unix epoch.
std::string Rfc3339Micros(int64_t unix_us);

}  // namespace pointmark::evidence
