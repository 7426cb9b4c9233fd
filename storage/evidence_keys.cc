#include "storage/evidence_keys.h"

#include <openssl/crypto.h>

#include "evidence/ed25519.h"
#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr char kSelect[] =
    "SELECT version, public_key, created_at_us, sealed, "
    "version = (SELECT MAX(version) FROM evidence_keys) FROM evidence_keys ";

std::string Aad(int64_t version, std::string_view public_key) {
  std::string aad = "pointmark.evidence-key.v1";
  for (int i = 7; i >= 0; --i) {
    aad.push_back(static_cast<char>((static_cast<uint64_t>(version) >> (8 * i)) & 0xff));
  }
  aad.append(public_key);
  return aad;
}

EvidenceKeyInfo ReadInfo(const Statement& st) {
  EvidenceKeyInfo info;
  info.version = st.ColumnInt64(0);
  info.public_key = st.ColumnBlob(1);
  info.created_at_us = st.ColumnInt64(2);
  info.primary = st.ColumnInt64(4) != 0;
  return info;
}

std::string Describe(int64_t version) { return "evidence key version " + std::to_string(version); }

}  // namespace

EvidenceSigningKey::~EvidenceSigningKey() { OPENSSL_cleanse(seed.data(), seed.size()); }

EvidenceKeys::EvidenceKeys(Database* db, const Clock* clock, std::string wrap_key)
    : db_(db), clock_(clock), wrap_key_(std::move(wrap_key)) {}

EvidenceKeys::~EvidenceKeys() { OPENSSL_cleanse(wrap_key_.data(), wrap_key_.size()); }

Result<EvidenceKeyInfo> EvidenceKeys::Rotate() {
  PM_ASSIGN_OR_RETURN(int64_t version,
                      db_->QueryInt64("SELECT COALESCE(MAX(version), 0) + 1 FROM evidence_keys"));
  PM_ASSIGN_OR_RETURN(evidence::Ed25519KeyPair pair, evidence::GenerateEd25519());
  PM_ASSIGN_OR_RETURN(std::string sealed,
                      AesGcmSeal(wrap_key_, pair.private_seed, Aad(version, pair.public_key)));
  EvidenceKeyInfo info;
  info.version = version;
  info.public_key = pair.public_key;
  info.created_at_us = (*clock_)();
  info.primary = true;
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("INSERT INTO evidence_keys (version, public_key, sealed, "
                                   "created_at_us) VALUES (?1, ?2, ?3, ?4)"));
  st.Bind(1, version).BindBlob(2, info.public_key).BindBlob(3, sealed).Bind(4, info.created_at_us);
  PM_RETURN_IF_ERROR(st.Run());
  return info;
}

Result<std::vector<EvidenceKeyInfo>> EvidenceKeys::List() {
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string(kSelect) + "ORDER BY version"));
  std::vector<EvidenceKeyInfo> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    out.push_back(ReadInfo(st));
  }
  return out;
}

Result<EvidenceKeyInfo> EvidenceKeys::Get(int64_t version) {
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string(kSelect) + "WHERE version = ?1"));
  st.Bind(1, version);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound(Describe(version) + " does not exist");
  return ReadInfo(st);
}

Result<EvidenceSigningKey> EvidenceKeys::Signer() {
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare(std::string(kSelect) + "ORDER BY version DESC LIMIT 1"));
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("the escrow has no evidence key");
  EvidenceSigningKey key;
  key.version = st.ColumnInt64(0);
  key.public_key = st.ColumnBlob(1);
  Result<std::string> seed =
      AesGcmOpen(wrap_key_, st.ColumnBlob(3), Aad(key.version, key.public_key));
  if (!seed.ok()) return DataLoss(Describe(key.version) + ": " + seed.status().message());
  key.seed = std::move(*seed);
  Result<std::string> derived = evidence::Ed25519PublicKey(key.seed);
  if (!derived.ok() || *derived != key.public_key) {
    return DataLoss(Describe(key.version) + ": its seed does not give its public key");
  }
  return key;
}

}  // namespace pointmark::storage
