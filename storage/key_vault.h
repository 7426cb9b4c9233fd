// Named watermarking keys with versions, stored only encrypted.
//
// Each version's 32 random bytes (RAND_bytes) are sealed with AES-256-GCM under
// the key-wrapping key (HKDF of the master key), with a fresh 96-bit nonce and
// the AAD "pointmark.key.v1" || row id || name || version, so a ciphertext
// copied into another row does not decrypt (kDataLoss).
//
// Versions: Create makes version 1, Rotate adds version n+1 and makes it the
// primary (the one new embeddings use); older versions remain for verifying
// old assets. A version is active or disabled. A disabled version is refused
// for every use, embedding and verification alike, with kFailedPrecondition;
// enabling it again restores it. The primary version cannot be disabled
// (kFailedPrecondition: rotate first), so every key always has a usable primary.
//
// Names: 1-64 characters of [a-z0-9._-], starting with a letter or digit.
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"

namespace pointmark::storage {

enum class KeyState { kActive, kDisabled };
std::string_view KeyStateName(KeyState state);  // "active" / "disabled"

// Metadata only; never carries key material.
struct KeyVersionInfo {
  std::string name;
  int64_t version = 0;
  KeyState state = KeyState::kActive;
  bool primary = false;
  int64_t created_at_us = 0;
};

// Decrypted key material, for the server's internal use only (Embed/Verify).
// Never log it or send it to a client.
struct KeyMaterial {
  std::string name;
  int64_t version = 0;
  std::string secret;  // 32 raw bytes; usable directly as core's SecretKey
  ~KeyMaterial();      // cleanses `secret`
  KeyMaterial() = default;
  KeyMaterial(const KeyMaterial&) = default;
  KeyMaterial& operator=(const KeyMaterial&) = default;
  KeyMaterial(KeyMaterial&&) = default;
  KeyMaterial& operator=(KeyMaterial&&) = default;
};

class KeyVault {
 public:
  // Constructed by Escrow. `wrap_key` is 32 bytes; all pointers must outlive this.
  KeyVault(Database* db, const Clock* clock, std::string wrap_key);
  ~KeyVault();  // cleanses the wrapping key

  // Version 1 of a new key; kAlreadyExists if the name is taken.
  Result<KeyVersionInfo> Create(std::string_view name);
  // Adds the next version as the new primary; kNotFound for an unknown name.
  Result<KeyVersionInfo> Rotate(std::string_view name);
  // All versions of `name` (kNotFound if none), or of every key if `name` is
  // empty; ordered by name, then version.
  Result<std::vector<KeyVersionInfo>> List(std::string_view name = {});
  Result<KeyVersionInfo> Get(std::string_view name, int64_t version);
  // kNotFound; disabling the primary is kFailedPrecondition. Idempotent.
  Result<KeyVersionInfo> Disable(std::string_view name, int64_t version);
  Result<KeyVersionInfo> Enable(std::string_view name, int64_t version);

  // kNotFound; kFailedPrecondition if the version is disabled; kDataLoss if the
  // ciphertext does not authenticate (tampering or a wrong master key).
  Result<KeyMaterial> GetKeyMaterial(std::string_view name, int64_t version);
  // The primary version's material (what Embed uses).
  Result<KeyMaterial> GetPrimaryKeyMaterial(std::string_view name);

 private:
  Result<KeyVersionInfo> Insert(std::string_view name, int64_t version);
  Result<KeyVersionInfo> SetState(std::string_view name, int64_t version, KeyState state);
  Database* db_;
  const Clock* clock_;
  std::string wrap_key_;
};

// kInvalidArgument with the rule if `name` is not a valid key name.
Status ValidateKeyName(std::string_view name);

}  // namespace pointmark::storage
