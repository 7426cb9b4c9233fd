#include "storage/master_key.h"

#include <openssl/crypto.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

std::string_view Trim(std::string_view s) {
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; };
  while (!s.empty() && space(s.front())) s.remove_prefix(1);
  while (!s.empty() && space(s.back())) s.remove_suffix(1);
  return s;
}

FileSystem& Fs(FileSystem* fs) { return fs != nullptr ? *fs : *FileSystem::Default(); }

// The file-mode rule of master_key.h. Files that do not exist are left to the
// reader, which reports kNotFound.
Status CheckKeyFileMode(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return Status::Ok();
  const mode_t mode = st.st_mode & 0777;
  const bool others = (mode & 0007) != 0;
  const bool group_write = (mode & 0020) != 0;
  const bool foreign_group_read = (mode & 0040) != 0 && st.st_gid != ::getegid();
  if (!others && !group_write && !foreign_group_read) return Status::Ok();
  char octal[8];
  std::snprintf(octal, sizeof octal, "%04o", static_cast<unsigned>(mode));
  const char* why = others        ? "others can access it"
                    : group_write ? "its group can write it"
                                  : "another group can read it";
  return FailedPrecondition("master key file " + path + " has mode " + octal + ": " + why +
                            "; chmod 600 " + path);
}

}  // namespace

MasterKey::~MasterKey() {
  if (!bytes_.empty()) OPENSSL_cleanse(bytes_.data(), bytes_.size());
}

Result<MasterKey> MasterKey::FromBytes(std::string_view raw) {
  if (raw.size() != kMasterKeySize) {
    return InvalidArgument("master key has " + std::to_string(raw.size()) + " bytes, needs 32");
  }
  return MasterKey(std::string(raw));
}

Result<MasterKey> MasterKey::FromHex(std::string_view hex) {
  hex = Trim(hex);
  if (hex.size() != 2 * kMasterKeySize) {
    return InvalidArgument("hex master key has " + std::to_string(hex.size()) +
                           " characters, needs 64");
  }
  Result<std::string> raw = HexDecode(hex);
  if (!raw.ok()) return InvalidArgument("master key is not valid hex");
  Result<MasterKey> key = FromBytes(*raw);
  OPENSSL_cleanse(raw->data(), raw->size());
  return key;
}

Result<MasterKey> MasterKey::FromFile(const std::string& path, FileSystem* fs) {
  PM_RETURN_IF_ERROR(CheckKeyFileMode(path));
  PM_ASSIGN_OR_RETURN(std::string content, ReadFileToString(Fs(fs), path));
  Result<MasterKey> key = content.size() == kMasterKeySize ? FromBytes(content) : FromHex(content);
  OPENSSL_cleanse(content.data(), content.size());
  if (!key.ok()) {
    return InvalidArgument("master key file " + path +
                           " must hold 64 hex characters or exactly 32 raw bytes");
  }
  return key;
}

Result<MasterKey> MasterKey::FromEnv(const std::string& name) {
  const char* value = std::getenv(name.c_str());
  if (value == nullptr || *value == '\0')
    return NotFound("environment variable " + name + " is not set");
  Result<MasterKey> key = FromHex(value);
  if (!key.ok())
    return InvalidArgument("environment variable " + name + " must hold 64 hex characters");
  return key;
}

Result<MasterKey> MasterKey::CreateFile(const std::string& path, FileSystem* fs) {
  PM_ASSIGN_OR_RETURN(std::string raw, RandomBytes(kMasterKeySize));
  MasterKey key(std::move(raw));
  std::string hex = HexEncode(key.bytes()) + "\n";
  Status s;
  {
    Result<std::unique_ptr<WritableFile>> file = Fs(fs).NewWritableFile(path);
    if (!file.ok()) {
      s = file.status();
    } else {
      s = (*file)->Append(hex);
      if (s.ok()) s = (*file)->Sync();
      if (s.ok()) s = (*file)->Close();
      if (s.ok()) {
        const size_t slash = path.rfind('/');
        s = Fs(fs).SyncDir(slash == std::string::npos ? "."
                           : slash == 0               ? "/"
                                                      : path.substr(0, slash));
      }
      if (!s.ok()) (void)Fs(fs).DeleteFile(path);
    }
  }
  OPENSSL_cleanse(hex.data(), hex.size());
  if (!s.ok()) return s.WithContext("create master key file");
  return key;
}

Result<MasterKey> MasterKey::Load(const MasterKeyOptions& options) {
  if (!options.file.empty()) {
    Result<MasterKey> key = FromFile(options.file, options.fs);
    if (key.ok() || key.status().code() != StatusCode::kNotFound || !options.create_if_missing) {
      return key;
    }
    return CreateFile(options.file, options.fs);
  }
  if (options.env_var.empty()) return NotFound("no master key file or environment variable given");
  Result<MasterKey> key = FromEnv(options.env_var);
  if (key.ok() && options.clear_env_after_read) {
    if (char* value = std::getenv(options.env_var.c_str()); value != nullptr) {
      OPENSSL_cleanse(value, std::strlen(value));
    }
    ::unsetenv(options.env_var.c_str());
  }
  return key;
}

}  // namespace pointmark::storage
