// The claim report: one self-contained HTML page (inline CSS and SVG, no
// script that runs, nothing fetched) rendered from a claim payload
// (docs/evidence.md). Every value the page shows is taken from the payload,
// and the payload itself is embedded, so `CheckReport` (report_check.h) can
// re-render the page and compare it byte for byte.
//
// Pure and deterministic: one payload and signature give one byte string.
// Thread-safe.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace pointmark::evidence {

// The signature block of a signed report. Absent for the lab's unsigned
// reports, which say so on the page.
struct ReportSignature {
  std::string algorithm = "ed25519";
  int64_t key_version = 0;        // the server's evidence key version
  std::string public_key_sha256;  // hex SHA-256 of the raw 32-byte public key
  std::string signature_base64;   // over the payload's canonical bytes
};

// What a report file carries, as RenderReportHtml embedded it.
struct EmbeddedReport {
  std::string payload;  // the canonical JSON bytes that were signed
  std::optional<ReportSignature> signature;
};

// The page for `payload_canonical` (CanonicalJson of a payload, claim_payload.h).
// kInvalidArgument naming the key when the payload is not a claim payload of
// a known format, or a value the page needs has the wrong type.
Result<std::string> RenderReportHtml(std::string_view payload_canonical,
                                     const std::optional<ReportSignature>& signature);

// Reads the embedded payload and signature back. kInvalidArgument ("not a
// pointmark claim report") when the markers are missing, or when the file
// was cut short (the closing marker is missing) - the caller maps it to its
// exit code 3.
Result<EmbeddedReport> ExtractReport(std::string_view html);

}  // namespace pointmark::evidence
