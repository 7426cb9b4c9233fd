// Key-derived watermark bits and pseudo-random signs (docs/method.md embedding steps 5-7)
// and the primitives they use, each pinned by known-answer tests.
//
// All functions are pure and thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/geometry/pca.h"

namespace pointmark {

using Sha1Digest = std::array<uint8_t, 20>;
using Sha256Digest = std::array<uint8_t, 32>;

Sha1Digest Sha1(std::string_view bytes);      // FIPS 180-1, via OpenSSL
Sha256Digest Sha256(std::string_view bytes);  // FIPS 180-4, via OpenSSL
std::string ToHex(const uint8_t* data, size_t size);
template <size_t N>
std::string ToHex(const std::array<uint8_t, N>& d) {
  return ToHex(d.data(), N);
}

// `bytes` cryptographically random bytes (OpenSSL RAND_bytes): a fresh key.
std::string RandomBytes(size_t bytes);

// Numerical Recipes' ran3 (Knuth's subtractive generator, MBIG = 1e9,
// MSEED = 161803398): uniform deviates in [0, 1). The paper's PRNG.
class Ran3 {
 public:
  explicit Ran3(int64_t seed);
  double Next();

 private:
  std::array<int64_t, 56> ma_{};
  int inext_ = 0;
  int inextp_ = 31;
};

// The canonical byte string f_e ++ f_v of a PCA frame: its 3 eigenvalues then
// the 9 axis components (column by column), each printed with "%.17g",
// separated by ','. Exact for the same input cloud on any IEEE-754 machine.
std::string CanonicalFrameBytes(const PcaFrame& frame);

// H = SHA-1(K ++ f_e ++ f_v) (step 5): the paper's hash, the same for every
// copy of one cloud under one key.
Sha1Digest WatermarkHash(std::string_view key, const PcaFrame& frame);

// A copy's own secret [ours]: 16 random bytes drawn at each Embed and kept in
// its record, so that copies of one cloud under one key carry unrelated marks.
using CopyNonce = std::array<uint8_t, 16>;

// K_c = HMAC-SHA-256(K, "pointmark copy" ++ nonce), 32 bytes: the key a
// copy's H is derived from in place of K.
std::string CopyKey(std::string_view key, const CopyNonce& nonce);

// H of one copy: SHA-1(K_c ++ f_e ++ f_v) with a nonce, the paper's
// SHA-1(K ++ f_e ++ f_v) without one (records of format version 1).
Sha1Digest WatermarkHash(std::string_view key, const PcaFrame& frame,
                         const std::optional<CopyNonce>& nonce);

// A fresh nonce from RandomBytes.
CopyNonce RandomCopyNonce();

// W_1..W_w: bit i-1 of H, most significant bit of H[0] first (step 5).
std::vector<uint8_t> WatermarkBits(const Sha1Digest& hash, int bits);

// Which generator draws the pseudo-random signs p_j (docs/method.md embedding step 7).
enum class PrngMode {
  kKeyed,  // HMAC-SHA-256(H, counter) stream: the default (a 160-bit seed).
  kPaper,  // Numerical Recipes' RAN3 seeded with CRC-32(H), as the paper.
};

// "keyed", "paper".
std::string_view PrngModeName(PrngMode mode);
// The inverse of PrngModeName; any other name is kInvalidArgument.
Result<PrngMode> ParsePrngMode(std::string_view name);

// The m signs p_j in {-1, +1} of one patch (step 7).
// kPaper: r_j = ran3 seeded with -CRC-32(H), the same sequence in every patch;
// p_j = -1 if r_j < 0.5. kKeyed [ours]: bits of HMAC-SHA-256(H, "pointmark
// signs" ++ patch ++ block), independent per patch; p_j = -1 for a 0 bit.
std::vector<int8_t> ChipSigns(const Sha1Digest& hash, PrngMode mode, size_t patch, int m);

}  // namespace pointmark
