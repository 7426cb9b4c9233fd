// The escrow master key: 32 bytes from which the key-wrapping key and the
// audit MAC key are derived (HKDF-SHA-256, see docs/storage.md).
//
// Accepted encodings, in a file or an environment variable: 64 hex characters
// (surrounding whitespace ignored), or, in a file only, exactly 32 raw bytes.
// A key file must not be readable by others, nor by a group other than the
// process's own (a Kubernetes Secret mounted 0440 with the pod's fsGroup is
// fine; 0644 is not), nor writable by its group.
// The key is never logged; the class has no printing support and wipes its
// bytes on destruction. Thread-safe for concurrent reads.
#pragma once

#include <string>
#include <string_view>

#include "base/status.h"
#include "storage/file_system.h"

namespace pointmark::storage {

inline constexpr size_t kMasterKeySize = 32;

struct MasterKeyOptions {
  // Key file path. Empty: use the environment variable. Default empty.
  std::string file;
  // Environment variable consulted when `file` is empty. Default "POINTMARK_MASTER_KEY".
  std::string env_var = "POINTMARK_MASTER_KEY";
  // With a non-empty `file` that does not exist, create it (see CreateFile).
  // Default false: a missing file is kNotFound.
  bool create_if_missing = false;
  // Not owned. Default: FileSystem::Default().
  FileSystem* fs = nullptr;
  // After reading the key from the environment variable, overwrite its value
  // in place and unset it, so that child processes and /proc/PID/environ do
  // not show it. Call before other threads read the environment. Default true.
  bool clear_env_after_read = true;
};

class MasterKey {
 public:
  // kInvalidArgument unless `raw` is 32 bytes.
  static Result<MasterKey> FromBytes(std::string_view raw);
  // kInvalidArgument unless 64 hex characters (after trimming whitespace).
  static Result<MasterKey> FromHex(std::string_view hex);
  // kFailedPrecondition when the file's mode breaks the rule above.
  static Result<MasterKey> FromFile(const std::string& path, FileSystem* fs = nullptr);
  // kNotFound if the variable is unset or empty.
  static Result<MasterKey> FromEnv(const std::string& name);
  // Generates a key with RAND_bytes and writes it as hex + '\n' to a new file
  // with mode 0600, fsync'ed; kAlreadyExists if `path` exists.
  static Result<MasterKey> CreateFile(const std::string& path, FileSystem* fs = nullptr);
  // The policy of MasterKeyOptions; kNotFound naming what was tried if no key.
  static Result<MasterKey> Load(const MasterKeyOptions& options);

  MasterKey(const MasterKey& other) = default;
  MasterKey& operator=(const MasterKey& other) = default;
  MasterKey(MasterKey&& other) noexcept = default;
  MasterKey& operator=(MasterKey&& other) noexcept = default;
  ~MasterKey();

  // The raw 32 bytes. Handle with care: never log or return to a client.
  std::string_view bytes() const { return std::string_view(bytes_.data(), bytes_.size()); }

 private:
  explicit MasterKey(std::string raw) : bytes_(std::move(raw)) {}
  std::string bytes_;
};

}  // namespace pointmark::storage
