#include "server/upload.h"

namespace pointmark::server {

Status UploadBuffer::OnHeader(uint64_t declared_size) {
  if (has_header_) return InvalidArgument("the header was sent twice; send it once, first");
  if (declared_size > max_bytes_) {
    return ResourceExhausted("declared upload of " + std::to_string(declared_size) +
                             " bytes exceeds the limit of " + std::to_string(max_bytes_) +
                             " bytes");
  }
  has_header_ = true;
  declared_ = declared_size;
  if (declared_ > 0) bytes_.reserve(declared_);
  return Status::Ok();
}

Status UploadBuffer::OnChunk(std::string_view data) {
  if (!has_header_) return InvalidArgument("a data chunk arrived before the header");
  uint64_t total = bytes_.size() + data.size();
  if (total > max_bytes_) {
    return ResourceExhausted("upload exceeds the limit of " + std::to_string(max_bytes_) +
                             " bytes (received " + std::to_string(total) + " so far)");
  }
  if (declared_ > 0 && total > declared_) {
    return InvalidArgument("upload is larger than its declared size_bytes " +
                           std::to_string(declared_) + " (received " + std::to_string(total) + ")");
  }
  bytes_.append(data);
  return Status::Ok();
}

Status UploadBuffer::Finish() const {
  if (!has_header_) return InvalidArgument("the stream ended without a header");
  if (bytes_.empty())
    return InvalidArgument("the upload is empty: no data chunks after the header");
  if (declared_ > 0 && bytes_.size() != declared_) {
    return InvalidArgument("upload has " + std::to_string(bytes_.size()) +
                           " bytes, the header declared size_bytes " + std::to_string(declared_));
  }
  return Status::Ok();
}

}  // namespace pointmark::server
