// The escrow record's on-disk format (spec: docs/record-format.md).
//
// A record holds what extraction needs besides the key and the original:
// parameters, the original's PCA frame, digests, the patch layout and,
// optionally, every patch's basis. The watermark hash H is never written (it
// is as secret as the key). Little-endian, versioned, and closed by a SHA-256
// of everything before it; parsing checks the checksum first and every count
// against the bytes that remain before allocating.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/extract/global_registration.h"
#include "core/watermark.h"

namespace pointmark {

// Version 2 adds the copy nonce; records without one are still written, and
// read, as version 1 (docs/record-format.md).
inline constexpr uint32_t kRecordFormatVersion = 2;
inline constexpr uint32_t kBasisFormatVersion = 1;

// `with_bases` writes record.bases (which must then hold one per patch).
Result<std::string> SerializeRecord(const EmbedRecord& record, bool with_bases);

// Errors: kDataLoss for a bad checksum or truncation, kInvalidArgument for a
// wrong magic or an unsupported version. watermark_hash is left zero.
Result<EmbedRecord> ParseRecord(std::string_view bytes);

// A record parsed without copying its bases: `record` holds everything but
// the bases (record.bases is empty), and `bases` the undecoded body of each
// patch's basis, pointing into the parsed bytes (which must outlive the view).
// Lets a verifier decode one basis per worker (ParseRecordBasis) instead of
// holding a second copy of them all. `bases` is empty when the record has none.
struct RecordView {
  EmbedRecord record;
  std::vector<std::string_view> bases;
};
// Same checks and errors as ParseRecord (the checksum covers the bases too;
// their counts are checked here, their values when decoded).
Result<RecordView> ParseRecordView(std::string_view bytes);
// The same parse without the checksum pass, for a caller that runs
// CheckRecordChecksum beside other work (the pass is a SHA-256 of every byte:
// 20 ms for the bunny's 30 MB). Every count is still checked against the
// bytes, so a corrupt record cannot make the parse read out of bounds; but
// nothing built on the view (a decoded basis, a verdict) may be acted on
// before CheckRecordChecksum has returned OK for the same bytes.
Result<RecordView> ParseRecordViewUnverified(std::string_view bytes);
// The checksum pass of ParseRecordView alone: kDataLoss on a mismatch or
// truncation, kInvalidArgument for a wrong magic.
Status CheckRecordChecksum(std::string_view bytes);
// Decodes one entry of RecordView::bases. kDataLoss when it is malformed.
Result<PatchBasis> ParseRecordBasis(std::string_view body);

// Writes a record with bases straight into a file: every basis goes to its
// final offset as soon as it is computed, from any thread and in any order,
// so an embedder needs neither all bases in memory nor a scratch copy. The
// file's bytes end up identical to SerializeRecord(record, true).
//
// Offsets follow from the patch layout alone: patch k's basis has
// m = floor(size_k / u) columns (as Embed computes them).
//
// Thread safety: WriteBasis may be called concurrently for distinct patches;
// Create and Finish not concurrently with anything else.
class RecordFileWriter {
 public:
  // Creates (truncates) `path` for records with `layout`'s parameters and
  // patches; the digests may still be unset (Finish writes the header).
  static Result<RecordFileWriter> Create(const std::string& path, const EmbedRecord& layout);

  RecordFileWriter(RecordFileWriter&&) noexcept;
  RecordFileWriter& operator=(RecordFileWriter&&) noexcept;
  // Closes the file if Finish was not reached; the incomplete file stays.
  ~RecordFileWriter();

  // Writes patch k's basis at its offset. kInvalidArgument when k is out of
  // range or the basis is not size_k x floor(size_k / u); kInternal on I/O errors.
  Status WriteBasis(size_t k, const PatchBasis& basis);

  // Writes the header and layout of `record` (the same parameters and patches
  // as at Create, now with digests), then the checksum of everything before
  // it (reading the bases back), and closes the file. Returns the file size.
  // kFailedPrecondition when a basis is missing or the layout differs.
  Result<int64_t> Finish(const EmbedRecord& record);

 private:
  struct State;
  explicit RecordFileWriter(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// One patch's basis, for eigenvector caches (float32 vectors, float64 eigenvalues).
std::string SerializeBasis(const PatchBasis& basis);
Result<PatchBasis> ParseBasis(std::string_view bytes);

// Version 2 adds the own-surface offsets; version 1 (without) is read too.
inline constexpr uint32_t kFeaturesFormatVersion = 2;
// Which projection rules the own-surface offsets were made by: 1 =
// ProjectOntoOwnSurface with MlsOptions' defaults. Bump it when those change;
// offsets of another rule are dropped on reading.
inline constexpr uint32_t kOwnSurfaceRule = 1;

// The original's global-registration descriptors (ComputeOriginalFeatures),
// computed at embedding time and kept with the escrow so that verifying a
// suspect in an unknown pose pays only for the suspect's, and its own-surface
// offsets when derived (AddOwnSurfaceReference). The options that shape the
// descriptors (voxel_fraction, normal_neighbors, feature_radius_voxels) are
// written too.
std::string SerializeFeatures(const OriginalFeatures& features,
                              const GlobalRegistrationOptions& options);
// Errors as ParseRecord; kFailedPrecondition when the features were computed
// with other descriptor options than `options` (the caller recomputes them).
Result<OriginalFeatures> ParseFeatures(std::string_view bytes,
                                       const GlobalRegistrationOptions& options);

}  // namespace pointmark
