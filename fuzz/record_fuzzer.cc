// Fuzz target: the escrow's binary formats (docs/record-format.md): records,
// cached bases, registration features and asset signatures.
//
// Input: one selector byte, then the file. Selector bit 0..1 picks the format;
// bit 2 set means "seal the file first": the trailing checksum (SHA-256, or the
// signature's CRC-32 and total_bytes) is recomputed, so that mutations reach
// the field checks behind it instead of stopping at a checksum mismatch.
#include <cstring>
#include <string>

#include "base/crc32.h"
#include "core/identify/asset_signature.h"
#include "core/record_io.h"
#include "core/watermark_bits.h"
#include "fuzz/fuzz_check.h"

namespace pointmark::fuzz {
namespace {

void SealWithSha256(std::string* bytes) {
  if (bytes->size() < 32) return;
  const size_t body = bytes->size() - 32;
  const Sha256Digest digest = Sha256(std::string_view(*bytes).substr(0, body));
  std::memcpy(bytes->data() + body, digest.data(), 32);
}

// total_bytes (u64 at offset 12) and the closing CRC-32, little-endian.
void SealSignature(std::string* bytes) {
  if (bytes->size() < 24) return;
  const uint64_t total = bytes->size();
  for (int i = 0; i < 8; ++i) (*bytes)[12 + i] = static_cast<char>((total >> (8 * i)) & 0xff);
  const size_t body = bytes->size() - 4;
  const uint32_t crc = Crc32(std::string_view(*bytes).substr(0, body));
  for (int i = 0; i < 4; ++i) (*bytes)[body + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
}

// A record parses whole exactly when its view and every basis in it do, and
// what parses serializes back to the same bytes.
void CheckRecord(const std::string& bytes) {
  Result<EmbedRecord> record = ParseRecord(bytes);
  Result<RecordView> view = ParseRecordView(bytes);
  if (!record.ok()) {
    if (view.ok()) {
      bool all_bases = true;
      for (std::string_view body : view->bases) all_bases &= ParseRecordBasis(body).ok();
      PM_FUZZ_CHECK(!all_bases);  // the view accepted what the whole parse refused
    }
    return;
  }
  PM_FUZZ_CHECK(view.ok());
  PM_FUZZ_CHECK(view->bases.size() == record->bases.size());
  for (std::string_view body : view->bases) PM_FUZZ_CHECK(ParseRecordBasis(body).ok());
  Result<std::string> again = SerializeRecord(*record, !record->bases.empty());
  PM_FUZZ_CHECK(again.ok());
  PM_FUZZ_CHECK_SAME_BYTES(*again, bytes);
}

void CheckBasis(const std::string& bytes) {
  Result<PatchBasis> basis = ParseBasis(bytes);
  if (!basis.ok()) return;
  PM_FUZZ_CHECK_SAME_BYTES(SerializeBasis(*basis), bytes);
}

void CheckFeatures(const std::string& bytes) {
  // Parsed against the default options; other options are a clean refusal.
  Result<OriginalFeatures> features = ParseFeatures(bytes, GlobalRegistrationOptions{});
  if (!features.ok()) return;
  PM_FUZZ_CHECK(features->points.rows() == features->fpfh.rows());
  PM_FUZZ_CHECK(features->points.allFinite());
}

void CheckSignature(const std::string& bytes) {
  Result<AssetSignature> signature = ParseSignature(bytes);
  if (!signature.ok()) return;
  Result<std::string> again = SerializeSignature(*signature);
  PM_FUZZ_CHECK(again.ok());
  PM_FUZZ_CHECK_SAME_BYTES(*again, bytes);
}

}  // namespace
}  // namespace pointmark::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace pointmark::fuzz;
  if (size == 0) return 0;
  const uint8_t selector = data[0];
  std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  const bool seal = (selector & 4) != 0;
  switch (selector & 3) {
    case 0:
      if (seal) SealWithSha256(&bytes);
      CheckRecord(bytes);
      break;
    case 1:
      if (seal) SealWithSha256(&bytes);
      CheckBasis(bytes);
      break;
    case 2:
      if (seal) SealWithSha256(&bytes);
      CheckFeatures(bytes);
      break;
    default:
      if (seal) SealSignature(&bytes);
      CheckSignature(bytes);
      break;
  }
  return 0;
}
