// Conversions between the wire messages (pointmark.v1) and the plain types of
// the service classes. Requests are validated here (kInvalidArgument naming the
// field), so the services see only well-formed input; responses never carry
// key material or token secrets except CreateTokenResponse.secret.
#pragma once

#include <google/protobuf/timestamp.pb.h>

#include <cstdint>

#include "base/status.h"
#include "core/watermark.h"
#include "pointmark/v1/admin.pb.h"
#include "pointmark/v1/watermark.pb.h"
#include "server/admin_services.h"
#include "server/asset_view.h"
#include "server/embed_service.h"
#include "server/verify_service.h"

namespace pointmark::server {

namespace pb = ::pointmark::v1;

// Unset (zero) fields take core's defaults (WatermarkParams{}); prng is
// "keyed" (or empty) or "paper". Ranges are checked by WatermarkParams::Validate.
Result<WatermarkParams> ParamsFromProto(const pb::WatermarkParams& in);
void ParamsToProto(const WatermarkParams& in, pb::WatermarkParams* out);
void DistortionToProto(const Distortion& in, pb::Distortion* out);

Result<EmbedRequestData> EmbedHeaderFromProto(const pb::EmbedHeader& in);
void EmbedResultToProto(const EmbedOutcome& in, pb::EmbedResult* out);

// Correspondences need 3 finite numbers on each side; p_threshold 0 = 1e-6.
Result<VerifyRequestData> VerifyHeaderFromProto(const pb::VerifyHeader& in);
void VerifyReportToProto(const VerifyOutcome& in, pb::VerifyReport* out);

void AssetToProto(const AssetView& in, pb::Asset* out);
void KeyVersionToProto(const storage::KeyVersionInfo& in, pb::KeyVersion* out);
void TokenToProto(const storage::TokenInfo& in, pb::Token* out);
void ClaimToProto(const storage::Claim& in, pb::Claim* out);
// Reads the claim filters; timestamps must be valid (seconds >= 0, nanos in range).
Result<ClaimQuery> ClaimQueryFromProto(const pb::ListClaimsRequest& in);

void TimestampFromMicros(int64_t us, google::protobuf::Timestamp* out);
Result<int64_t> MicrosFromTimestamp(const google::protobuf::Timestamp& in);

}  // namespace pointmark::server
