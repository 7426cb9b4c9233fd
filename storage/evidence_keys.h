// The server's evidence keys: Ed25519 key pairs that sign claim payloads
// (docs/evidence.md). Version 1 is made when the escrow is first opened
// (Escrow::Open, audited); Rotate adds the next version, which signs from then
// on. Every version's public key stays listed, so a report signed before a
// rotation keeps checking against its own key.
//
// Each private seed (32 bytes) is sealed with AES-256-GCM under its own
// key-wrapping key (HKDF of the master key, "evidence-key-wrap"), with the AAD
// "pointmark.evidence-key.v1" || version || public key, so a sealed seed moved
// to another row, or paired with another public key, does not open (kDataLoss).
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"

namespace pointmark::storage {

struct EvidenceKeyInfo {
  int64_t version = 0;
  std::string public_key;  // 32 raw bytes
  int64_t created_at_us = 0;
  bool primary = false;  // the newest version: the one that signs
};

// A version's private seed, for signing inside the server only. Never log
// it or send it anywhere.
struct EvidenceSigningKey {
  int64_t version = 0;
  std::string public_key;  // 32 raw bytes
  std::string seed;        // 32 raw bytes; cleansed by the destructor
  ~EvidenceSigningKey();
  EvidenceSigningKey() = default;
  EvidenceSigningKey(const EvidenceSigningKey&) = default;
  EvidenceSigningKey& operator=(const EvidenceSigningKey&) = default;
  EvidenceSigningKey(EvidenceSigningKey&&) = default;
  EvidenceSigningKey& operator=(EvidenceSigningKey&&) = default;
};

class EvidenceKeys {
 public:
  // Constructed by Escrow. `wrap_key` is 32 bytes; pointers must outlive this.
  EvidenceKeys(Database* db, const Clock* clock, std::string wrap_key);
  ~EvidenceKeys();  // cleanses the wrapping key

  // Adds the next version (1 when there is none) and returns it.
  Result<EvidenceKeyInfo> Rotate();
  // Every version, oldest first (empty before the first Rotate).
  Result<std::vector<EvidenceKeyInfo>> List();
  // kNotFound for an unknown version.
  Result<EvidenceKeyInfo> Get(int64_t version);
  // The newest version with its seed. kNotFound when there is none; kDataLoss
  // when the seed does not unseal or does not give the listed public key.
  Result<EvidenceSigningKey> Signer();

 private:
  Database* db_;
  const Clock* clock_;
  std::string wrap_key_;
};

}  // namespace pointmark::storage
