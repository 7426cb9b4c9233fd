// Local file I/O for the streaming calls: a chunked reader for uploads and an
// output file that appears under its final name only when complete.
//
// Neither class holds more than one chunk in memory. Not thread-safe: each
// object is used by one thread at a time.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace pointmark::client {

// Upload chunk size: 1 MiB keeps each message far below gRPC's 4 MiB limit
// while amortising per-message overhead.
inline constexpr size_t kChunkBytes = 1 << 20;

class ChunkedFileReader {
 public:
  // Opens `path` for reading; the error names the path and the OS reason.
  static std::optional<std::string> Open(const std::string& path,
                                         std::unique_ptr<ChunkedFileReader>* out);
  ~ChunkedFileReader();
  ChunkedFileReader(const ChunkedFileReader&) = delete;
  ChunkedFileReader& operator=(const ChunkedFileReader&) = delete;

  // Replaces `*chunk` with the next up to kChunkBytes bytes. Returns false at
  // the end of the file (chunk empty) or on a read error (`*error` set).
  bool Next(std::string* chunk, std::string* error);

  uint64_t size() const { return size_; }  // size at open time, bytes
  uint64_t bytes_read() const { return bytes_read_; }

 private:
  ChunkedFileReader(int fd, std::string path, uint64_t size)
      : fd_(fd), path_(std::move(path)), size_(size) {}
  int fd_;
  std::string path_;
  uint64_t size_;
  uint64_t bytes_read_ = 0;
};

// Writes to a temporary file next to the destination and renames it over the
// destination in Commit(). Destroying the object without a successful Commit
// removes the temporary file, so a failed or interrupted call leaves neither
// a partial file nor a changed destination. Also computes the SHA-256 of the
// bytes written, to check against the digest the server reports.
class AtomicOutputFile {
 public:
  static std::optional<std::string> Open(const std::string& path,
                                         std::unique_ptr<AtomicOutputFile>* out);
  ~AtomicOutputFile();
  AtomicOutputFile(const AtomicOutputFile&) = delete;
  AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;

  std::optional<std::string> Append(std::string_view data);
  // fsyncs, closes and renames onto the destination. Call at most once.
  std::optional<std::string> Commit();

  uint64_t bytes_written() const { return bytes_written_; }
  // Lower-case hex SHA-256 of everything appended so far.
  std::string Sha256Hex() const;

 private:
  struct Digest;
  AtomicOutputFile(int fd, std::string temp_path, std::string final_path);

  int fd_;
  std::string temp_path_;
  std::string final_path_;
  uint64_t bytes_written_ = 0;
  bool committed_ = false;
  std::unique_ptr<Digest> digest_;
};

}  // namespace pointmark::client
