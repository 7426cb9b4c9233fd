// The escrow record's on-disk format (spec: docs/record-format.md).
//
// A record holds what extraction needs besides the key and the original:
// parameters, the original's PCA frame, digests, the patch layout and,
// optionally, every patch's basis. The watermark hash H is never written (it
// is as secret as the key). Little-endian, versioned, and closed by a SHA-256
// of everything before it; parsing checks the checksum first and every count
// against the bytes that remain before allocating.
#pragma once

#include <functional>
#include <string>
#include <string_view>

#include "core/status.h"
#include "core/watermark.h"

namespace pointmark {

inline constexpr uint32_t kRecordFormatVersion = 1;
inline constexpr uint32_t kBasisFormatVersion = 1;

// `with_bases` writes record.bases (which must then hold one per patch).
Result<std::string> SerializeRecord(const EmbedRecord& record, bool with_bases);

// Streams a record with bases to `sink` without holding them all: the header
// and layout of `record` (whose own `bases` are ignored), then basis(k) for
// k = 0, 1, ... in order, then the checksum. Bytes are identical to
// SerializeRecord with bases.
using ByteSink = std::function<Status(std::string_view)>;
Status WriteRecordWithBases(const EmbedRecord& record, const std::function<Result<PatchBasis>(size_t)>& basis,
                            const ByteSink& sink);
// Errors: kDataLoss for a bad checksum or truncation, kInvalidArgument for a
// wrong magic or an unsupported version. watermark_hash is left zero.
Result<EmbedRecord> ParseRecord(std::string_view bytes);

// One patch's basis, for eigenvector caches (float32 vectors, float64 eigenvalues).
std::string SerializeBasis(const PatchBasis& basis);
Result<PatchBasis> ParseBasis(std::string_view bytes);

}  // namespace pointmark
