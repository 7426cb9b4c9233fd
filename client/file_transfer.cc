#include "client/file_transfer.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>

namespace pointmark::client {
namespace {

std::string OsError(const std::string& what, const std::string& path) {
  return what + " " + path + ": " + std::strerror(errno);
}

}  // namespace

std::optional<std::string> ChunkedFileReader::Open(const std::string& path,
                                                   std::unique_ptr<ChunkedFileReader>* out) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return OsError("cannot open", path);
  struct stat st;
  if (::fstat(fd, &st) != 0) {
    std::string error = OsError("cannot stat", path);
    ::close(fd);
    return error;
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    return "not a regular file: " + path;
  }
  out->reset(new ChunkedFileReader(fd, path, static_cast<uint64_t>(st.st_size)));
  return std::nullopt;
}

ChunkedFileReader::~ChunkedFileReader() { ::close(fd_); }

bool ChunkedFileReader::Next(std::string* chunk, std::string* error) {
  chunk->resize(kChunkBytes);
  size_t filled = 0;
  while (filled < kChunkBytes) {
    const ssize_t n = ::read(fd_, chunk->data() + filled, kChunkBytes - filled);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      *error = OsError("cannot read", path_);
      chunk->clear();
      return false;
    }
    if (n == 0) break;
    filled += static_cast<size_t>(n);
  }
  chunk->resize(filled);
  bytes_read_ += filled;
  return filled > 0;
}

struct AtomicOutputFile::Digest {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  ~Digest() { EVP_MD_CTX_free(ctx); }
};

AtomicOutputFile::AtomicOutputFile(int fd, std::string temp_path, std::string final_path)
    : fd_(fd),
      temp_path_(std::move(temp_path)),
      final_path_(std::move(final_path)),
      digest_(std::make_unique<Digest>()) {
  EVP_DigestInit_ex(digest_->ctx, EVP_sha256(), nullptr);
}

std::optional<std::string> AtomicOutputFile::Open(const std::string& path,
                                                  std::unique_ptr<AtomicOutputFile>* out) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return "output is a directory: " + path;
  // Same directory as the destination, so the final rename cannot cross file
  // systems. O_EXCL with a random suffix instead of mkstemp: mkstemp forces
  // mode 0600, while the output should get the usual umask-derived mode.
  const fs::path dest(path);
  const std::string dir = dest.has_parent_path() ? dest.parent_path().string() : ".";
  std::random_device entropy;
  for (int attempt = 0; attempt < 16; ++attempt) {
    char suffix[32];
    std::snprintf(suffix, sizeof suffix, ".%08x.part", entropy());
    const std::string temp = (fs::path(dir) / ("." + dest.filename().string() + suffix)).string();
    const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      out->reset(new AtomicOutputFile(fd, temp, path));
      return std::nullopt;
    }
    if (errno != EEXIST) return OsError("cannot create a file in", dir);
  }
  return "cannot create a temporary file in " + dir;
}

AtomicOutputFile::~AtomicOutputFile() {
  if (committed_) return;
  if (fd_ >= 0) ::close(fd_);
  ::unlink(temp_path_.c_str());
}

std::optional<std::string> AtomicOutputFile::Append(std::string_view data) {
  EVP_DigestUpdate(digest_->ctx, data.data(), data.size());
  while (!data.empty()) {
    const ssize_t n = ::write(fd_, data.data(), data.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return OsError("cannot write", temp_path_);
    data.remove_prefix(static_cast<size_t>(n));
    bytes_written_ += static_cast<uint64_t>(n);
  }
  return std::nullopt;
}

std::optional<std::string> AtomicOutputFile::Commit() {
  if (::fsync(fd_) != 0) return OsError("cannot flush", temp_path_);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) return OsError("cannot close", temp_path_);
  if (::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    return OsError("cannot rename the output to", final_path_);
  }
  committed_ = true;
  return std::nullopt;
}

std::string AtomicOutputFile::Sha256Hex() const {
  // Finalise a copy so the running digest can keep going.
  EVP_MD_CTX* copy = EVP_MD_CTX_new();
  EVP_MD_CTX_copy_ex(copy, digest_->ctx);
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(copy, md, &len);
  EVP_MD_CTX_free(copy);
  static const char kHex[] = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) {
    hex += kHex[md[i] >> 4];
    hex += kHex[md[i] & 15];
  }
  return hex;
}

}  // namespace pointmark::client
