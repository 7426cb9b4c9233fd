// Ed25519 signatures (RFC 8032) through OpenSSL 3's EVP interface, for the
// server's evidence key: it signs claim payloads, and anyone holding the
// public key checks them offline.
//
// Keys travel as raw bytes inside the project (32-byte seed, 32-byte public
// key) and as PEM (SubjectPublicKeyInfo) to the outside. Thread-safe.
#pragma once

#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark::evidence {

inline constexpr size_t kEd25519KeySize = 32;
inline constexpr size_t kEd25519SignatureSize = 64;

struct Ed25519KeyPair {
  std::string private_seed;  // 32 raw bytes; secret, cleansed by the destructor
  std::string public_key;    // 32 raw bytes
  ~Ed25519KeyPair();
  Ed25519KeyPair() = default;
  Ed25519KeyPair(const Ed25519KeyPair&) = default;
  Ed25519KeyPair& operator=(const Ed25519KeyPair&) = default;
  Ed25519KeyPair(Ed25519KeyPair&&) = default;
  Ed25519KeyPair& operator=(Ed25519KeyPair&&) = default;
};

// A fresh key pair from OpenSSL's CSPRNG; kInternal if OpenSSL fails.
Result<Ed25519KeyPair> GenerateEd25519();
// The public key of a 32-byte seed; kInvalidArgument for another size.
Result<std::string> Ed25519PublicKey(std::string_view private_seed);
// 64 raw bytes; kInvalidArgument for a seed that is not 32 bytes.
Result<std::string> Ed25519Sign(std::string_view private_seed, std::string_view message);
// True only for a valid signature of `message` under `public_key` (32 raw
// bytes); any other size of key or signature is simply not valid.
bool Ed25519Verify(std::string_view public_key, std::string_view message,
                   std::string_view signature);

// PEM "PUBLIC KEY" (SubjectPublicKeyInfo) of a raw public key, and back.
// kInvalidArgument when the text is not the PEM of an Ed25519 public key.
Result<std::string> Ed25519PublicKeyToPem(std::string_view public_key);
Result<std::string> Ed25519PublicKeyFromPem(std::string_view pem);

std::string Sha256Hex(std::string_view data);  // 64 lowercase hex chars

}  // namespace pointmark::evidence
