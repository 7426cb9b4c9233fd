// Cryptographic primitives used by storage/ (thin wrappers over OpenSSL 3).
//
// All functions are thread-safe (no shared mutable state). Byte strings are
// carried in std::string; "raw" means binary, "hex" means lowercase hex.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark::storage {

inline constexpr size_t kSha256Size = 32;
inline constexpr size_t kAesGcmNonceSize = 12;
inline constexpr size_t kAesGcmTagSize = 16;

// Incremental SHA-256 (for streaming blobs). Not thread-safe per instance.
class Sha256Hasher {
 public:
  Sha256Hasher();
  ~Sha256Hasher();
  Sha256Hasher(const Sha256Hasher&) = delete;
  Sha256Hasher& operator=(const Sha256Hasher&) = delete;

  void Update(std::string_view data);
  // Returns the 32-byte raw digest; the hasher is reset afterwards.
  std::string Finish();

 private:
  struct Ctx;
  Ctx* ctx_;
};

std::string Sha256(std::string_view data);                            // raw, 32 bytes
std::string Sha256Hex(std::string_view data);                         // 64 lowercase hex chars
std::string HmacSha256(std::string_view key, std::string_view data);  // raw, 32 bytes

// HKDF-SHA-256 (RFC 5869) through EVP_KDF.
Result<std::string> HkdfSha256(std::string_view ikm, std::string_view salt, std::string_view info,
                               size_t length);

// `n` bytes from OpenSSL's CSPRNG (RAND_bytes); kInternal if it is not seeded.
Result<std::string> RandomBytes(size_t n);

// AES-256-GCM. Seal returns nonce(12) || ciphertext || tag(16) with a fresh
// random nonce. Open fails with kDataLoss if the key, AAD or bytes differ.
// `key` must be 32 bytes (kInvalidArgument otherwise).
Result<std::string> AesGcmSeal(std::string_view key, std::string_view plaintext,
                               std::string_view aad);
Result<std::string> AesGcmOpen(std::string_view key, std::string_view sealed, std::string_view aad);

// Constant-time for equal lengths (CRYPTO_memcmp); different lengths -> false.
bool ConstantTimeEquals(std::string_view a, std::string_view b);

std::string HexEncode(std::string_view raw);
Result<std::string> HexDecode(std::string_view hex);  // accepts upper or lower case
// RFC 4648 section 5 alphabet, no padding.
std::string Base64UrlEncode(std::string_view raw);
Result<std::string> Base64UrlDecode(std::string_view text);

// True for exactly 64 lowercase hex characters (the form blob and input hashes take).
bool IsSha256Hex(std::string_view s);

}  // namespace pointmark::storage
