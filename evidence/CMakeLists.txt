# evidence: what a claim shows and how anyone checks it - the claim payload,
# its Ed25519 signature, the self-contained HTML report with its SVG pictures
# and charts, and the offline check. Depends on base only (and OpenSSL), so the
# thin client and the lab link it without the escrow.
find_package(nlohmann_json 3 REQUIRED)
add_library(pointmark_evidence STATIC
  base64.cc
  claim_payload.cc
  ed25519.cc
  report_check.cc
  report_html.cc
  views.cc)
target_include_directories(pointmark_evidence PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_evidence
  PUBLIC pointmark_base nlohmann_json::nlohmann_json
  PRIVATE OpenSSL::Crypto)
