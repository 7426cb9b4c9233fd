// Claim payloads for the evidence tests, built as the server builds them
// (evidence/claim_payload.h): a present and an absent Verify, a Trace, an
// Identify, and the lab's unsigned one, with fixed values the tests look for.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "evidence/report_html.h"

namespace pointmark::evidence::test_payloads {

inline constexpr int kPatches = 30;
inline constexpr const char* kOriginalSha =
    "3f9a0c2b7d1e4f5a6b8c9d0e1f2a3b4c5d6e7f8091a2b3c4d5e6f708192a3b4c";
inline constexpr const char* kMarkedSha =
    "b7e21d04c39f5a68e7d2c1b0a9f8e7d6c5b4a39281706f5e4d3c2b1a09f8e7d6";
inline constexpr const char* kSuspectSha =
    "5d41402abc4b2a76b9719d911017c592e8b9f7a6c5d4e3f2a1b0c9d8e7f6a5b4";
inline constexpr const char* kAuditHash =
    "9c1e77aa04b3f2d1e0c9b8a7f6e5d4c3b2a1908f7e6d5c4b3a29180f7e6d5c4b";
inline constexpr const char* kKeySha =
    "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";
inline constexpr int64_t kAuditSeq = 4812;

nlohmann::json PresentVerifyPayload();
nlohmann::json AbsentVerifyPayload();
nlohmann::json UnsignedLabPayload();  // "signed": false, issuer pointmark-lab
nlohmann::json TracePayload(bool present);
nlohmann::json IdentifyPayload(bool present);
// A signature block of the right shape (not a valid signature).
ReportSignature TestSignature();

}  // namespace pointmark::evidence::test_payloads
