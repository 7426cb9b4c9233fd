#include "storage/key_vault.h"

#include <openssl/crypto.h>

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr size_t kKeySize = 32;
constexpr char kSelect[] =
    "SELECT id, name, version, state, is_primary, created_at_us, sealed FROM key_versions ";

struct Row {
  int64_t id = 0;
  KeyVersionInfo info;
  std::string sealed;
};

Row ReadRow(const Statement& st) {
  Row r;
  r.id = st.ColumnInt64(0);
  r.info.name = st.ColumnText(1);
  r.info.version = st.ColumnInt64(2);
  r.info.state = st.ColumnText(3) == "disabled" ? KeyState::kDisabled : KeyState::kActive;
  r.info.primary = st.ColumnInt64(4) != 0;
  r.info.created_at_us = st.ColumnInt64(5);
  r.sealed = st.ColumnBlob(6);
  return r;
}

// Binds the ciphertext to its row: id, name and version, length-prefixed.
std::string Aad(int64_t id, std::string_view name, int64_t version) {
  std::string aad = "pointmark.key.v1";
  auto put64 = [&](uint64_t v) {
    for (int i = 7; i >= 0; --i) aad.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
  };
  put64(static_cast<uint64_t>(id));
  put64(name.size());
  aad.append(name);
  put64(static_cast<uint64_t>(version));
  return aad;
}

std::string Describe(std::string_view name, int64_t version) {
  return "key '" + std::string(name) + "' version " + std::to_string(version);
}

Result<Row> Find(Database& db, std::string_view name, int64_t version) {
  PM_ASSIGN_OR_RETURN(Statement st,
                      db.Prepare(std::string(kSelect) + "WHERE name = ?1 AND version = ?2"));
  st.Bind(1, name).Bind(2, version);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound(Describe(name, version) + " does not exist");
  return ReadRow(st);
}

}  // namespace

std::string_view KeyStateName(KeyState state) {
  return state == KeyState::kActive ? "active" : "disabled";
}

Status ValidateKeyName(std::string_view name) {
  auto alnum = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9'); };
  bool ok = !name.empty() && name.size() <= 64 && alnum(name[0]);
  for (char c : name) ok = ok && (alnum(c) || c == '.' || c == '_' || c == '-');
  if (!ok) {
    return InvalidArgument(
        "key name '" + std::string(name.substr(0, 80)) +
        "' must be 1-64 characters of [a-z0-9._-] starting with a letter or digit");
  }
  return Status::Ok();
}

KeyMaterial::~KeyMaterial() { OPENSSL_cleanse(secret.data(), secret.size()); }

KeyVault::KeyVault(Database* db, const Clock* clock, std::string wrap_key)
    : db_(db), clock_(clock), wrap_key_(std::move(wrap_key)) {}

KeyVault::~KeyVault() { OPENSSL_cleanse(wrap_key_.data(), wrap_key_.size()); }

Result<KeyVersionInfo> KeyVault::Insert(std::string_view name, int64_t version) {
  PM_ASSIGN_OR_RETURN(int64_t id,
                      db_->QueryInt64("SELECT COALESCE(MAX(id), 0) + 1 FROM key_versions"));
  PM_ASSIGN_OR_RETURN(std::string secret, RandomBytes(kKeySize));
  Result<std::string> sealed = AesGcmSeal(wrap_key_, secret, Aad(id, name, version));
  OPENSSL_cleanse(secret.data(), secret.size());
  if (!sealed.ok()) return sealed.status();

  KeyVersionInfo info;
  info.name = std::string(name);
  info.version = version;
  info.state = KeyState::kActive;
  info.primary = true;
  info.created_at_us = (*clock_)();
  PM_ASSIGN_OR_RETURN(Statement demote,
                      db_->Prepare("UPDATE key_versions SET is_primary = 0 WHERE name = ?1"));
  demote.Bind(1, name);
  PM_RETURN_IF_ERROR(demote.Run());
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(
          "INSERT INTO key_versions (id, name, version, state, is_primary, created_at_us, sealed) "
          "VALUES (?1, ?2, ?3, 'active', 1, ?4, ?5)"));
  st.Bind(1, id).Bind(2, name).Bind(3, version).Bind(4, info.created_at_us).BindBlob(5, *sealed);
  Status s = st.Run();
  if (s.code() == StatusCode::kAlreadyExists)
    return AlreadyExists(Describe(name, version) + " already exists");
  PM_RETURN_IF_ERROR(s);
  return info;
}

Result<KeyVersionInfo> KeyVault::Create(std::string_view name) {
  PM_RETURN_IF_ERROR(ValidateKeyName(name));
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare("SELECT 1 FROM key_versions WHERE name = ?1"));
  st.Bind(1, name);
  PM_ASSIGN_OR_RETURN(bool exists, st.Step());
  if (exists)
    return AlreadyExists("key '" + std::string(name) + "' already exists; rotate it instead");
  return Insert(name, 1);
}

Result<KeyVersionInfo> KeyVault::Rotate(std::string_view name) {
  PM_RETURN_IF_ERROR(ValidateKeyName(name));
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("SELECT MAX(version) FROM key_versions WHERE name = ?1"));
  st.Bind(1, name);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row || st.IsNull(0)) return NotFound("key '" + std::string(name) + "' does not exist");
  return Insert(name, st.ColumnInt64(0) + 1);
}

Result<std::vector<KeyVersionInfo>> KeyVault::List(std::string_view name) {
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(std::string(kSelect) + "WHERE ?1 = '' OR name = ?1 ORDER BY name, version"));
  st.Bind(1, name);
  std::vector<KeyVersionInfo> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    out.push_back(ReadRow(st).info);
  }
  if (out.empty() && !name.empty())
    return NotFound("key '" + std::string(name) + "' does not exist");
  return out;
}

Result<KeyVersionInfo> KeyVault::Get(std::string_view name, int64_t version) {
  PM_ASSIGN_OR_RETURN(Row r, Find(*db_, name, version));
  return r.info;
}

Result<KeyVersionInfo> KeyVault::SetState(std::string_view name, int64_t version, KeyState state) {
  PM_ASSIGN_OR_RETURN(Row r, Find(*db_, name, version));
  if (state == KeyState::kDisabled && r.info.primary) {
    return FailedPrecondition(Describe(name, version) +
                              " is the primary version and cannot be disabled; rotate first");
  }
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("UPDATE key_versions SET state = ?1 WHERE id = ?2"));
  st.Bind(1, KeyStateName(state)).Bind(2, r.id);
  PM_RETURN_IF_ERROR(st.Run());
  r.info.state = state;
  return r.info;
}

Result<KeyVersionInfo> KeyVault::Disable(std::string_view name, int64_t version) {
  return SetState(name, version, KeyState::kDisabled);
}

Result<KeyVersionInfo> KeyVault::Enable(std::string_view name, int64_t version) {
  return SetState(name, version, KeyState::kActive);
}

Result<KeyMaterial> KeyVault::GetKeyMaterial(std::string_view name, int64_t version) {
  PM_ASSIGN_OR_RETURN(Row r, Find(*db_, name, version));
  if (r.info.state == KeyState::kDisabled) {
    return FailedPrecondition(Describe(name, version) + " is disabled");
  }
  Result<std::string> secret = AesGcmOpen(wrap_key_, r.sealed, Aad(r.id, name, version));
  if (!secret.ok()) return DataLoss(Describe(name, version) + ": " + secret.status().message());
  if (secret->size() != kKeySize)
    return DataLoss(Describe(name, version) + " has a malformed secret");
  KeyMaterial material;
  material.name = std::string(name);
  material.version = version;
  material.secret = std::move(*secret);
  return material;
}

Result<KeyMaterial> KeyVault::GetPrimaryKeyMaterial(std::string_view name) {
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT version FROM key_versions WHERE name = ?1 AND is_primary = 1"));
  st.Bind(1, name);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("key '" + std::string(name) + "' does not exist");
  return GetKeyMaterial(name, st.ColumnInt64(0));
}

}  // namespace pointmark::storage
