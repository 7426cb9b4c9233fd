#include "core/record_io.h"

#include <openssl/evp.h>

#include <cstring>

namespace pointmark {
namespace {

constexpr char kRecordMagic[8] = {'P', 'M', 'R', 'E', 'C', 'O', 'R', 'D'};
constexpr char kBasisMagic[8] = {'P', 'M', 'B', 'A', 'S', 'I', 'S', '1'};
constexpr size_t kChecksumSize = 32;

// Appends fixed-width little-endian values (the project targets little-endian
// hosts) to a buffer, handing full buffers to an optional sink and hashing
// everything it emits.
class Writer {
 public:
  explicit Writer(ByteSink sink = nullptr) : sink_(std::move(sink)), ctx_(EVP_MD_CTX_new()) {
    EVP_DigestInit_ex(ctx_, EVP_sha256(), nullptr);
  }
  ~Writer() { EVP_MD_CTX_free(ctx_); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  template <typename T>
  void Put(T v) {
    static_assert(std::is_arithmetic_v<T>);
    PutBytes(&v, sizeof v);
  }
  void PutBytes(const void* p, size_t n) {
    if (n > 0) out_.append(static_cast<const char*>(p), n);  // p may be null when n == 0
  }
  // Hands what is buffered to the sink (a no-op without one).
  Status Flush() {
    if (!sink_ || out_.empty()) return Status::Ok();
    EVP_DigestUpdate(ctx_, out_.data(), out_.size());
    Status s = sink_(out_);
    out_.clear();
    return s;
  }
  // Appends the SHA-256 of everything written; returns the unsent bytes.
  Result<std::string> Finish() {
    EVP_DigestUpdate(ctx_, out_.data(), out_.size());
    unsigned char sum[32];
    unsigned int len = 0;
    EVP_DigestFinal_ex(ctx_, sum, &len);
    if (sink_) {
      PM_RETURN_IF_ERROR(sink_(out_));
      PM_RETURN_IF_ERROR(sink_(std::string_view(reinterpret_cast<const char*>(sum), sizeof sum)));
      return std::string();
    }
    out_.append(reinterpret_cast<const char*>(sum), sizeof sum);
    return std::move(out_);
  }

 private:
  ByteSink sink_;
  EVP_MD_CTX* ctx_;
  std::string out_;
};

class Reader {
 public:
  Reader(std::string_view data, std::string_view what) : data_(data), what_(what) {}
  template <typename T>
  Status Get(T* v) {
    PM_RETURN_IF_ERROR(Need(sizeof(T), 1));
    std::memcpy(v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return Status::Ok();
  }
  Status GetBytes(void* p, size_t n) {
    PM_RETURN_IF_ERROR(Need(n, 1));
    if (n == 0) return Status::Ok();  // p may be null for an empty matrix
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
    return Status::Ok();
  }
  // Checks that count items of `size` bytes remain, without overflow.
  Status Need(size_t size, uint64_t count) const {
    const size_t left = data_.size() - pos_;
    if (size != 0 && count > left / size) {
      return DataLoss(std::string(what_) + " truncated at byte " + std::to_string(pos_) + ": needs " +
                      std::to_string(count) + " x " + std::to_string(size) + " bytes, " + std::to_string(left) +
                      " left");
    }
    return Status::Ok();
  }
  size_t position() const { return pos_; }
  bool done() const { return pos_ == data_.size(); }

 private:
  std::string_view data_;
  std::string_view what_;
  size_t pos_ = 0;
};

// Checks the trailing checksum and returns the body before it.
Result<std::string_view> VerifiedBody(std::string_view bytes, const char (&magic)[8], std::string_view what) {
  if (bytes.size() < sizeof magic + kChecksumSize) {
    return DataLoss(std::string(what) + " is " + std::to_string(bytes.size()) + " bytes, too short");
  }
  if (std::memcmp(bytes.data(), magic, sizeof magic) != 0) {
    return InvalidArgument(std::string(what) + " does not start with its magic bytes");
  }
  const std::string_view body = bytes.substr(0, bytes.size() - kChecksumSize);
  const Sha256Digest sum = Sha256(body);
  if (std::memcmp(sum.data(), bytes.data() + body.size(), kChecksumSize) != 0) {
    return DataLoss(std::string(what) + " checksum mismatch: the file is corrupt");
  }
  return body.substr(sizeof magic);
}

void PutBasis(Writer& w, const PatchBasis& b) {
  w.Put<uint32_t>(static_cast<uint32_t>(b.vectors.rows()));
  w.Put<uint32_t>(static_cast<uint32_t>(b.vectors.cols()));
  w.Put<uint32_t>(static_cast<uint32_t>(b.null_dimension));
  w.PutBytes(b.eigenvalues.data(), sizeof(double) * static_cast<size_t>(b.eigenvalues.size()));
  w.PutBytes(b.vectors.data(), sizeof(float) * static_cast<size_t>(b.vectors.size()));
}

Status GetBasis(Reader& r, PatchBasis* b) {
  uint32_t rows = 0, cols = 0, null_dim = 0;
  PM_RETURN_IF_ERROR(r.Get(&rows));
  PM_RETURN_IF_ERROR(r.Get(&cols));
  PM_RETURN_IF_ERROR(r.Get(&null_dim));
  PM_RETURN_IF_ERROR(r.Need(sizeof(double), cols));
  b->eigenvalues.resize(cols);
  PM_RETURN_IF_ERROR(r.GetBytes(b->eigenvalues.data(), sizeof(double) * cols));
  PM_RETURN_IF_ERROR(r.Need(sizeof(float), static_cast<uint64_t>(rows) * cols));
  b->vectors.resize(rows, cols);
  PM_RETURN_IF_ERROR(r.GetBytes(b->vectors.data(), sizeof(float) * static_cast<size_t>(rows) * cols));
  b->null_dimension = static_cast<int>(null_dim);
  return Status::Ok();
}

void PutHeaderAndLayout(Writer& w, const EmbedRecord& record, bool with_bases) {
  w.PutBytes(kRecordMagic, sizeof kRecordMagic);
  w.Put<uint32_t>(kRecordFormatVersion);
  w.Put<uint32_t>(with_bases ? 1u : 0u);
  const WatermarkParams& p = record.params;
  w.Put<int32_t>(p.bits);
  w.Put<int32_t>(p.chip_rate);
  w.Put<int32_t>(p.freq_usage);
  w.Put<double>(p.strength);
  w.Put<int32_t>(p.patch_size);
  w.Put<int32_t>(p.neighbors);
  w.Put<uint8_t>(p.prng == PrngMode::kPaper ? 1 : 0);
  w.Put<uint8_t>(p.colors ? 1 : 0);
  w.Put<uint8_t>(p.skip_null_space ? 1 : 0);
  w.Put<double>(p.color_strength);
  w.PutBytes(record.frame.centroid.data(), 3 * sizeof(double));
  w.PutBytes(record.frame.eigenvalues.data(), 3 * sizeof(double));
  w.PutBytes(record.frame.axes.data(), 9 * sizeof(double));
  w.Put<double>(record.diagonal);
  w.Put<int64_t>(record.point_count);
  w.PutBytes(record.original_digest.data(), 32);
  w.PutBytes(record.marked_digest.data(), 32);
  w.Put<uint32_t>(static_cast<uint32_t>(record.patches.size()));
  for (const auto& patch : record.patches) {
    w.Put<uint32_t>(static_cast<uint32_t>(patch.size()));
    w.PutBytes(patch.data(), sizeof(int32_t) * patch.size());
  }
}

}  // namespace

Result<std::string> SerializeRecord(const EmbedRecord& record, bool with_bases) {
  if (with_bases && record.bases.size() != record.patches.size()) {
    return InvalidArgument("record has " + std::to_string(record.bases.size()) + " bases for " +
                           std::to_string(record.patches.size()) + " patches");
  }
  Writer w;
  PutHeaderAndLayout(w, record, with_bases);
  if (with_bases) {
    for (const auto& b : record.bases) PutBasis(w, b);
  }
  return w.Finish();
}

Status WriteRecordWithBases(const EmbedRecord& record, const std::function<Result<PatchBasis>(size_t)>& basis,
                            const ByteSink& sink) {
  Writer w(sink);
  PutHeaderAndLayout(w, record, /*with_bases=*/true);
  for (size_t k = 0; k < record.patches.size(); ++k) {
    PM_RETURN_IF_ERROR(w.Flush());
    PM_ASSIGN_OR_RETURN(PatchBasis b, basis(k));
    PutBasis(w, b);
  }
  return w.Finish().status();
}

Result<EmbedRecord> ParseRecord(std::string_view bytes) {
  PM_ASSIGN_OR_RETURN(std::string_view body, VerifiedBody(bytes, kRecordMagic, "record"));
  Reader r(body, "record");
  uint32_t version = 0, flags = 0;
  PM_RETURN_IF_ERROR(r.Get(&version));
  if (version != kRecordFormatVersion) {
    return InvalidArgument("record format version " + std::to_string(version) + " is not supported (this build reads " +
                           std::to_string(kRecordFormatVersion) + ")");
  }
  PM_RETURN_IF_ERROR(r.Get(&flags));
  EmbedRecord rec;
  WatermarkParams& p = rec.params;
  int32_t i32 = 0;
  uint8_t u8 = 0;
  PM_RETURN_IF_ERROR(r.Get(&i32)); p.bits = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32)); p.chip_rate = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32)); p.freq_usage = i32;
  PM_RETURN_IF_ERROR(r.Get(&p.strength));
  PM_RETURN_IF_ERROR(r.Get(&i32)); p.patch_size = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32)); p.neighbors = i32;
  PM_RETURN_IF_ERROR(r.Get(&u8)); p.prng = u8 ? PrngMode::kPaper : PrngMode::kKeyed;
  PM_RETURN_IF_ERROR(r.Get(&u8)); p.colors = u8 != 0;
  PM_RETURN_IF_ERROR(r.Get(&u8)); p.skip_null_space = u8 != 0;
  PM_RETURN_IF_ERROR(r.Get(&p.color_strength));
  PM_RETURN_IF_ERROR(p.Validate().WithContext("record parameters"));
  PM_RETURN_IF_ERROR(r.GetBytes(rec.frame.centroid.data(), 3 * sizeof(double)));
  PM_RETURN_IF_ERROR(r.GetBytes(rec.frame.eigenvalues.data(), 3 * sizeof(double)));
  PM_RETURN_IF_ERROR(r.GetBytes(rec.frame.axes.data(), 9 * sizeof(double)));
  PM_RETURN_IF_ERROR(r.Get(&rec.diagonal));
  PM_RETURN_IF_ERROR(r.Get(&rec.point_count));
  PM_RETURN_IF_ERROR(r.GetBytes(rec.original_digest.data(), 32));
  PM_RETURN_IF_ERROR(r.GetBytes(rec.marked_digest.data(), 32));
  uint32_t patches = 0;
  PM_RETURN_IF_ERROR(r.Get(&patches));
  PM_RETURN_IF_ERROR(r.Need(sizeof(uint32_t), patches));
  rec.patches.resize(patches);
  for (auto& patch : rec.patches) {
    uint32_t size = 0;
    PM_RETURN_IF_ERROR(r.Get(&size));
    PM_RETURN_IF_ERROR(r.Need(sizeof(int32_t), size));
    patch.resize(size);
    PM_RETURN_IF_ERROR(r.GetBytes(patch.data(), sizeof(int32_t) * size));
  }
  if (flags & 1u) {
    rec.bases.resize(patches);
    for (auto& b : rec.bases) PM_RETURN_IF_ERROR(GetBasis(r, &b));
  }
  if (!r.done()) return DataLoss("record has " + std::to_string(body.size() - r.position()) + " trailing bytes");
  return rec;
}

std::string SerializeBasis(const PatchBasis& basis) {
  Writer w;
  w.PutBytes(kBasisMagic, sizeof kBasisMagic);
  w.Put<uint32_t>(kBasisFormatVersion);
  PutBasis(w, basis);
  return *w.Finish();  // without a sink, Finish cannot fail
}

Result<PatchBasis> ParseBasis(std::string_view bytes) {
  PM_ASSIGN_OR_RETURN(std::string_view body, VerifiedBody(bytes, kBasisMagic, "basis"));
  Reader r(body, "basis");
  uint32_t version = 0;
  PM_RETURN_IF_ERROR(r.Get(&version));
  if (version != kBasisFormatVersion) {
    return InvalidArgument("basis format version " + std::to_string(version) + " is not supported");
  }
  PatchBasis b;
  PM_RETURN_IF_ERROR(GetBasis(r, &b));
  if (!r.done()) return DataLoss("basis has trailing bytes");
  return b;
}

}  // namespace pointmark
