// Conversions between the wire messages (pointmark.v1) and the plain types of
// the service classes. Requests are validated here (kInvalidArgument naming the
// field), so the services see only well-formed input; responses never carry
// key material or token secrets except CreateTokenResponse.secret.
#pragma once

#include <google/protobuf/timestamp.pb.h>

#include <cstdint>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/watermark.h"
#include "pointmark/v1/admin.pb.h"
#include "pointmark/v1/watermark.pb.h"
#include "server/admin_services.h"
#include "server/asset_view.h"
#include "server/embed_service.h"
#include "server/identify_service.h"
#include "server/trace_service.h"
#include "server/verify_service.h"

namespace pointmark::server {

namespace pb = ::pointmark::v1;

// Longest header.name (a file name) accepted by Embed, Verify and Identify;
// external_id and recipient take at most 256 bytes.
inline constexpr size_t kMaxNameBytes = 1024;

// Unset (zero) fields take core's defaults (WatermarkParams{}); prng is
// "keyed" (or empty) or "paper". Ranges are checked by WatermarkParams::Validate.
Result<WatermarkParams> ParamsFromProto(const pb::WatermarkParams& in);
// patch_size is written resolved (never 0), as ParamsToJson does.
void ParamsToProto(const WatermarkParams& in, pb::WatermarkParams* out);
void DistortionToProto(const Distortion& in, pb::Distortion* out);
// `fraction` is clamped to [0, 1].
void ProgressToProto(std::string_view stage, double fraction, std::string_view message,
                     pb::Progress* out);
// A request's page_size; kInvalidArgument above 1,000,000 (the services apply
// their own, smaller limit).
Result<int> PageSizeFromProto(uint32_t page_size);

Result<EmbedRequestData> EmbedHeaderFromProto(const pb::EmbedHeader& in);
void EmbedResultToProto(const EmbedOutcome& in, pb::EmbedResult* out);

// Correspondences need 3 finite numbers on each side; p_threshold 0 = 1e-6.
Result<VerifyRequestData> VerifyHeaderFromProto(const pb::VerifyHeader& in);
void VerifyReportToProto(const VerifyOutcome& in, pb::VerifyReport* out);

// top_k 0 = 5, at most 20; p_threshold 0 = 1e-6, else in (0, 1).
Result<IdentifyRequestData> IdentifyHeaderFromProto(const pb::IdentifyHeader& in);
void IdentifyReportToProto(const IdentifyOutcome& in, pb::IdentifyReport* out);
// Trace takes the Verify header (VerifyHeaderFromProto).
void TraceReportToProto(const TraceOutcome& in, pb::TraceReport* out);

void AssetToProto(const AssetView& in, pb::Asset* out);
void AssetPageToProto(const storage::Page<AssetView>& in, pb::ListAssetsResponse* out);
void KeyVersionToProto(const storage::KeyVersionInfo& in, pb::KeyVersion* out);
void KeyVersionsToProto(const std::vector<storage::KeyVersionInfo>& in, pb::ListKeysResponse* out);
void TokenToProto(const storage::TokenInfo& in, pb::Token* out);
void TokensToProto(const std::vector<storage::TokenInfo>& in, pb::ListTokensResponse* out);
// The one response that carries a token secret.
void NewTokenToProto(const storage::NewToken& in, pb::CreateTokenResponse* out);
void ClaimToProto(const storage::Claim& in, pb::Claim* out);
void ClaimReportToProto(const ClaimReportOutcome& in, pb::ClaimReport* out);
void EvidenceKeyToProto(const storage::EvidenceKeyInfo& in, pb::EvidenceKey* out);
void EvidenceKeysToProto(const std::vector<storage::EvidenceKeyInfo>& in,
                         pb::ListEvidenceKeysResponse* out);
void ClaimPageToProto(const storage::Page<storage::Claim>& in, pb::ListClaimsResponse* out);
// Reads the claim filters; timestamps must be valid (seconds >= 0, nanos in range).
Result<ClaimQuery> ClaimQueryFromProto(const pb::ListClaimsRequest& in);
void AuditVerificationToProto(const storage::AuditVerification& in,
                              pb::VerifyAuditLogResponse* out);
// grace_seconds is the grace period in whole seconds (rounded down).
void GcOutcomeToProto(const GcOutcome& in, pb::CollectGarbageResponse* out);

void TimestampFromMicros(int64_t us, google::protobuf::Timestamp* out);
Result<int64_t> MicrosFromTimestamp(const google::protobuf::Timestamp& in);

}  // namespace pointmark::server
