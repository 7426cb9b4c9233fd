#include "core/io/cloud_io.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>
#include <variant>

#include "core/io/pcd_file.h"
#include "core/io/ply_file.h"
#include "core/io/xyz_file.h"

namespace pointmark {

namespace {

// Non-finite replacement values are refused here so that the codecs only
// deal with range.
Status CheckReplacement(const PointCloud& replacement, Eigen::Index expected) {
  if (replacement.positions.rows() != expected) {
    return InvalidArgument("replacement has " + std::to_string(replacement.positions.rows()) +
                           " points, the file has " + std::to_string(expected));
  }
  if (replacement.colors.rows() != 0 && replacement.colors.rows() != expected) {
    return InvalidArgument("replacement has " + std::to_string(replacement.colors.rows()) +
                           " colors for " + std::to_string(expected) +
                           " points (needs 0 or one per point)");
  }
  for (Eigen::Index i = 0; i < replacement.positions.rows(); ++i) {
    if (!replacement.positions.row(i).allFinite()) {
      return InvalidArgument("replacement point " + std::to_string(i) +
                             " has a non-finite coordinate");
    }
  }
  for (Eigen::Index i = 0; i < replacement.colors.rows(); ++i) {
    if (!replacement.colors.row(i).allFinite()) {
      return InvalidArgument("replacement point " + std::to_string(i) + " has a non-finite color");
    }
  }
  return Status::Ok();
}

}  // namespace

struct CloudFile::Impl {
  CloudFormat format;
  std::variant<PlyFile, PcdFile, XyzFile> file;
};

CloudFile::CloudFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CloudFile::CloudFile(CloudFile&&) noexcept = default;
CloudFile& CloudFile::operator=(CloudFile&&) noexcept = default;
CloudFile::CloudFile(const CloudFile& other) : impl_(std::make_unique<Impl>(*other.impl_)) {}
CloudFile& CloudFile::operator=(const CloudFile& other) {
  if (this != &other) impl_ = std::make_unique<Impl>(*other.impl_);
  return *this;
}
CloudFile::~CloudFile() = default;

Result<CloudFile> CloudFile::Parse(std::string_view bytes, CloudFormat format,
                                   const CloudReadOptions& options) {
  auto wrap = [&](auto parsed) -> Result<CloudFile> {
    if (!parsed.ok()) return parsed.status().WithContext(CloudFormatName(format));
    return CloudFile(std::make_unique<Impl>(Impl{format, std::move(parsed).value()}));
  };
  switch (format) {
    case CloudFormat::kPly:
      return wrap(PlyFile::Parse(bytes, options));
    case CloudFormat::kPcd:
      return wrap(PcdFile::Parse(bytes, options));
    case CloudFormat::kXyz:
      return wrap(XyzFile::Parse(bytes, options));
  }
  return InvalidArgument("unknown cloud format");
}

CloudFormat CloudFile::format() const { return impl_->format; }

const PointCloud& CloudFile::cloud() const {
  return std::visit([](const auto& f) -> const PointCloud& { return f.cloud(); }, impl_->file);
}

std::string CloudFile::Describe() const {
  return std::visit([](const auto& f) { return f.Describe(); }, impl_->file);
}

Result<std::string> CloudFile::Serialize(const PointCloud& replacement) const {
  PM_RETURN_IF_ERROR(CheckReplacement(replacement, cloud().size()));
  return std::visit([&](const auto& f) { return f.Serialize(replacement); }, impl_->file);
}

Result<std::string> SerializeNewCloud(const PointCloud& cloud, CloudFormat format) {
  if (cloud.size() == 0) return InvalidArgument("cannot write an empty cloud");
  PM_RETURN_IF_ERROR(CheckReplacement(cloud, cloud.size()));
  switch (format) {
    case CloudFormat::kPly:
      return PlyFile::SerializeNew(cloud);
    case CloudFormat::kPcd:
      return PcdFile::SerializeNew(cloud);
    case CloudFormat::kXyz:
      return XyzFile::SerializeNew(cloud);
  }
  return InvalidArgument("unknown cloud format");
}

namespace {

Status ErrnoStatus(const std::string& what, const std::string& path, int err) {
  std::string m = what + " " + path + ": " + std::strerror(err);
  if (err == ENOENT || err == ENOTDIR) return NotFound(std::move(m));
  if (err == EACCES || err == EPERM) return PermissionDenied(std::move(m));
  return Internal(std::move(m));
}

}  // namespace

Result<std::string> ReadFileToString(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return ErrnoStatus("cannot open", path, errno);
  // One read of the known size: growing the string chunk by chunk copies
  // (and page-faults in) the data several times over.
  std::string out;
  struct stat st;
  if (::fstat(::fileno(f), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    out.resize(static_cast<size_t>(st.st_size));
    out.resize(std::fread(out.data(), 1, out.size(), f));
  }
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) out.append(buf, n);
  const bool failed = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (failed) return ErrnoStatus("cannot read", path, err);
  return out;
}

Result<FileBuffer> FileBuffer::Read(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus("cannot open", path, errno);
  FileBuffer buffer;
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    PM_ASSIGN_OR_RETURN(buffer.fallback_, ReadFileToString(path));
    return buffer;
  }
  Status status;
  const auto size = static_cast<size_t>(st.st_size);
  if (size > 0) {
    constexpr size_t kHugePage = size_t{2} << 20;
    const size_t length = (size + kHugePage - 1) / kHugePage * kHugePage;
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) {
      status = ResourceExhausted("cannot allocate " + std::to_string(size) + " bytes for " + path);
    } else {
      buffer.data_ = p;
      buffer.mapped_ = length;
      ::madvise(p, length, MADV_HUGEPAGE);  // advice: fine if refused
    }
  }
  while (status.ok() && buffer.size_ < size) {
    const ssize_t got =
        ::read(fd, static_cast<char*>(buffer.data_) + buffer.size_, size - buffer.size_);
    if (got < 0 && errno == EINTR) continue;
    if (got < 0) status = ErrnoStatus("cannot read", path, errno);
    if (got <= 0) break;  // at the end early: the file shrank meanwhile
    buffer.size_ += static_cast<size_t>(got);
  }
  char extra;
  if (status.ok() && ::read(fd, &extra, 1) > 0)
    status = Internal(path + " grew while it was being read");
  ::close(fd);
  PM_RETURN_IF_ERROR(status);
  return buffer;
}

FileBuffer::FileBuffer(FileBuffer&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)),
      mapped_(std::exchange(other.mapped_, 0)),
      size_(std::exchange(other.size_, 0)),
      fallback_(std::move(other.fallback_)) {}

FileBuffer& FileBuffer::operator=(FileBuffer&& other) noexcept {
  if (this != &other) {
    if (data_ != nullptr) ::munmap(data_, mapped_);
    data_ = std::exchange(other.data_, nullptr);
    mapped_ = std::exchange(other.mapped_, 0);
    size_ = std::exchange(other.size_, 0);
    fallback_ = std::move(other.fallback_);
  }
  return *this;
}

FileBuffer::~FileBuffer() {
  if (data_ != nullptr) ::munmap(data_, mapped_);
}

std::string_view FileBuffer::bytes() const {
  if (data_ == nullptr) return fallback_;
  return {static_cast<const char*>(data_), size_};
}

Status WriteStringToFile(const std::string& path, std::string_view bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return ErrnoStatus("cannot create", path, errno);
  const size_t written = std::fwrite(bytes.data(), 1, bytes.size(), f);
  const int err = errno;
  const bool closed = std::fclose(f) == 0;
  if (written != bytes.size() || !closed) return ErrnoStatus("cannot write", path, err ? err : EIO);
  return Status::Ok();
}

Result<CloudFile> ReadCloudFile(const std::string& path, const CloudReadOptions& options) {
  PM_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  const CloudFormat format = DetectCloudFormat(path, std::string_view(bytes).substr(0, 64));
  Result<CloudFile> file = CloudFile::Parse(bytes, format, options);
  if (!file.ok()) return file.status().WithContext(path);
  return file;
}

}  // namespace pointmark
