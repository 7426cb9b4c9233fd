#include "core/record_io.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>

namespace pointmark {
namespace {

constexpr char kRecordMagic[8] = {'P', 'M', 'R', 'E', 'C', 'O', 'R', 'D'};
constexpr char kBasisMagic[8] = {'P', 'M', 'B', 'A', 'S', 'I', 'S', '1'};
constexpr char kFeaturesMagic[8] = {'P', 'M', 'F', 'E', 'A', 'T', 'S', '1'};
constexpr size_t kChecksumSize = 32;
// rows, cols and null_dimension before a basis's eigenvalues.
constexpr size_t kBasisHeadSize = 3 * sizeof(uint32_t);

// Bytes of a basis body with `rows` x `cols` vectors.
uint64_t BasisBodySize(uint64_t rows, uint64_t cols) {
  return kBasisHeadSize + sizeof(double) * cols + sizeof(float) * rows * cols;
}

// Appends fixed-width little-endian values (the project targets little-endian
// hosts) to a buffer; Finish closes it with the SHA-256 of its contents.
class Writer {
 public:
  void Reserve(size_t bytes) { out_.reserve(bytes); }
  template <typename T>
  void Put(T v) {
    static_assert(std::is_arithmetic_v<T>);
    PutBytes(&v, sizeof v);
  }
  void PutBytes(const void* p, size_t n) {
    if (n > 0) out_.append(static_cast<const char*>(p), n);  // p may be null when n == 0
  }
  // The bytes so far, without a checksum.
  std::string TakeBytes() { return std::move(out_); }
  std::string Finish() {
    const Sha256Digest sum = Sha256(out_);
    out_.append(reinterpret_cast<const char*>(sum.data()), sum.size());
    return std::move(out_);
  }

 private:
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
  // The next n bytes, unparsed.
  Result<std::string_view> Take(size_t n) {
    PM_RETURN_IF_ERROR(Need(n, 1));
    const std::string_view out = data_.substr(pos_, n);
    pos_ += n;
    return out;
  }
  // Checks that count items of `size` bytes remain, without overflow.
  Status Need(size_t size, uint64_t count) const {
    const size_t left = data_.size() - pos_;
    if (size != 0 && count > left / size) {
      return DataLoss(std::string(what_) + " truncated at byte " + std::to_string(pos_) +
                      ": needs " + std::to_string(count) + " x " + std::to_string(size) +
                      " bytes, " + std::to_string(left) + " left");
    }
    return Status::Ok();
  }
  size_t position() const { return pos_; }
  size_t left() const { return data_.size() - pos_; }
  bool done() const { return pos_ == data_.size(); }

 private:
  std::string_view data_;
  std::string_view what_;
  size_t pos_ = 0;
};

// Checks the size and magic; returns the body between the magic and the
// trailing checksum.
Result<std::string_view> FramedBody(std::string_view bytes, const char (&magic)[8],
                                    std::string_view what) {
  if (bytes.size() < sizeof magic + kChecksumSize) {
    return DataLoss(std::string(what) + " is " + std::to_string(bytes.size()) +
                    " bytes, too short");
  }
  if (std::memcmp(bytes.data(), magic, sizeof magic) != 0) {
    return InvalidArgument(std::string(what) + " does not start with its magic bytes");
  }
  return bytes.substr(sizeof magic, bytes.size() - kChecksumSize - sizeof magic);
}

// FramedBody, after checking the trailing checksum.
Result<std::string_view> VerifiedBody(std::string_view bytes, const char (&magic)[8],
                                      std::string_view what) {
  PM_ASSIGN_OR_RETURN(std::string_view body, FramedBody(bytes, magic, what));
  const std::string_view summed = bytes.substr(0, bytes.size() - kChecksumSize);
  const Sha256Digest sum = Sha256(summed);
  if (std::memcmp(sum.data(), bytes.data() + summed.size(), kChecksumSize) != 0) {
    return DataLoss(std::string(what) + " checksum mismatch: the file is corrupt");
  }
  return body;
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
  PM_RETURN_IF_ERROR(
      r.GetBytes(b->vectors.data(), sizeof(float) * static_cast<size_t>(rows) * cols));
  b->null_dimension = static_cast<int>(null_dim);
  return Status::Ok();
}

// Moves `r` past one basis body, checking its counts but not decoding it.
Status SkipBasis(Reader& r) {
  uint32_t rows = 0, cols = 0, null_dim = 0;
  PM_RETURN_IF_ERROR(r.Get(&rows));
  PM_RETURN_IF_ERROR(r.Get(&cols));
  PM_RETURN_IF_ERROR(r.Get(&null_dim));
  PM_RETURN_IF_ERROR(r.Need(sizeof(double), cols));
  PM_RETURN_IF_ERROR(r.Need(sizeof(float), static_cast<uint64_t>(rows) * cols));
  // Each part fits in what is left, so the sum cannot overflow; Take checks it.
  return r.Take(static_cast<size_t>(BasisBodySize(rows, cols) - kBasisHeadSize)).status();
}

void PutHeaderAndLayout(Writer& w, const EmbedRecord& record, bool with_bases) {
  w.PutBytes(kRecordMagic, sizeof kRecordMagic);
  // A record without a nonce keeps version 1, so that what parses serializes
  // back to the same bytes.
  w.Put<uint32_t>(record.copy_nonce ? kRecordFormatVersion : 1u);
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
  if (record.copy_nonce) w.PutBytes(record.copy_nonce->data(), record.copy_nonce->size());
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

size_t LayoutBytes(const EmbedRecord& record) {
  size_t bytes = 512;  // the fixed header, generously
  for (const auto& patch : record.patches)
    bytes += sizeof(uint32_t) + sizeof(int32_t) * patch.size();
  return bytes;
}

}  // namespace

Result<std::string> SerializeRecord(const EmbedRecord& record, bool with_bases) {
  if (with_bases && record.bases.size() != record.patches.size()) {
    return InvalidArgument("record has " + std::to_string(record.bases.size()) + " bases for " +
                           std::to_string(record.patches.size()) + " patches");
  }
  Writer w;
  size_t bytes = LayoutBytes(record) + kChecksumSize;
  if (with_bases) {
    for (const auto& b : record.bases) bytes += BasisBodySize(b.vectors.rows(), b.vectors.cols());
  }
  w.Reserve(bytes);
  PutHeaderAndLayout(w, record, with_bases);
  if (with_bases) {
    for (const auto& b : record.bases) PutBasis(w, b);
  }
  return w.Finish();
}

namespace {

// A patch as Embed writes it: not empty, indices strictly increasing within
// [0, point_count).
Status CheckPatchIndices(const std::vector<int32_t>& patch, int64_t point_count, size_t k) {
  if (patch.empty()) return DataLoss("record patch " + std::to_string(k) + " is empty");
  for (size_t i = 0; i < patch.size(); ++i) {
    const bool in_range = patch[i] >= 0 && patch[i] < point_count;
    if (!in_range || (i > 0 && patch[i] <= patch[i - 1])) {
      return DataLoss("record patch " + std::to_string(k) + " index " + std::to_string(i) + " is " +
                      std::to_string(patch[i]) + ": indices must increase within [0, " +
                      std::to_string(point_count) + ")");
    }
  }
  return Status::Ok();
}

}  // namespace

Status CheckRecordChecksum(std::string_view bytes) {
  return VerifiedBody(bytes, kRecordMagic, "record").status();
}

Result<RecordView> ParseRecordView(std::string_view bytes) {
  PM_RETURN_IF_ERROR(CheckRecordChecksum(bytes));
  return ParseRecordViewUnverified(bytes);
}

Result<RecordView> ParseRecordViewUnverified(std::string_view bytes) {
  PM_ASSIGN_OR_RETURN(std::string_view body, FramedBody(bytes, kRecordMagic, "record"));
  Reader r(body, "record");
  uint32_t version = 0, flags = 0;
  PM_RETURN_IF_ERROR(r.Get(&version));
  if (version != 1 && version != kRecordFormatVersion) {
    return InvalidArgument("record format version " + std::to_string(version) +
                           " is not supported (this build reads 1 to " +
                           std::to_string(kRecordFormatVersion) + ")");
  }
  PM_RETURN_IF_ERROR(r.Get(&flags));
  if ((flags & ~1u) != 0) return DataLoss("record has unknown flags " + std::to_string(flags));
  RecordView view;
  EmbedRecord& rec = view.record;
  WatermarkParams& p = rec.params;
  int32_t i32 = 0;
  PM_RETURN_IF_ERROR(r.Get(&i32));
  p.bits = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32));
  p.chip_rate = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32));
  p.freq_usage = i32;
  PM_RETURN_IF_ERROR(r.Get(&p.strength));
  PM_RETURN_IF_ERROR(r.Get(&i32));
  p.patch_size = i32;
  PM_RETURN_IF_ERROR(r.Get(&i32));
  p.neighbors = i32;
  // One encoding per record: a byte that is neither 0 nor 1 is damage.
  const auto get_bool = [&r](const char* name, bool* out) -> Status {
    uint8_t byte = 0;
    PM_RETURN_IF_ERROR(r.Get(&byte));
    if (byte > 1) {
      return DataLoss(std::string("record field ") + name + " is " + std::to_string(byte) +
                      ", not 0 or 1");
    }
    *out = byte == 1;
    return Status::Ok();
  };
  bool paper = false;
  PM_RETURN_IF_ERROR(get_bool("prng", &paper));
  p.prng = paper ? PrngMode::kPaper : PrngMode::kKeyed;
  PM_RETURN_IF_ERROR(get_bool("colors", &p.colors));
  PM_RETURN_IF_ERROR(get_bool("skip_null_space", &p.skip_null_space));
  PM_RETURN_IF_ERROR(r.Get(&p.color_strength));
  if (version >= 2) {
    rec.copy_nonce.emplace();
    PM_RETURN_IF_ERROR(r.GetBytes(rec.copy_nonce->data(), rec.copy_nonce->size()));
  }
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
  if (patches == 0) return DataLoss("record has no patches");
  rec.patches.resize(patches);
  for (size_t k = 0; k < rec.patches.size(); ++k) {
    auto& patch = rec.patches[k];
    uint32_t size = 0;
    PM_RETURN_IF_ERROR(r.Get(&size));
    PM_RETURN_IF_ERROR(r.Need(sizeof(int32_t), size));
    patch.resize(size);
    PM_RETURN_IF_ERROR(r.GetBytes(patch.data(), sizeof(int32_t) * size));
    PM_RETURN_IF_ERROR(CheckPatchIndices(patch, rec.point_count, k));
  }
  if (flags & 1u) {
    // Each basis needs at least its head: checked before reserving.
    PM_RETURN_IF_ERROR(r.Need(kBasisHeadSize, patches));
    view.bases.reserve(patches);
    for (uint32_t k = 0; k < patches; ++k) {
      const size_t at = r.position();
      PM_RETURN_IF_ERROR(SkipBasis(r));
      view.bases.push_back(body.substr(at, r.position() - at));
    }
  }
  if (!r.done())
    return DataLoss("record has " + std::to_string(body.size() - r.position()) + " trailing bytes");
  return view;
}

Result<PatchBasis> ParseRecordBasis(std::string_view body) {
  Reader r(body, "record basis");
  PatchBasis b;
  PM_RETURN_IF_ERROR(GetBasis(r, &b));
  if (!r.done())
    return DataLoss("record basis has " + std::to_string(r.left()) + " trailing bytes");
  return b;
}

Result<EmbedRecord> ParseRecord(std::string_view bytes) {
  PM_ASSIGN_OR_RETURN(RecordView view, ParseRecordView(bytes));
  view.record.bases.reserve(view.bases.size());
  for (std::string_view body : view.bases) {
    PM_ASSIGN_OR_RETURN(PatchBasis b, ParseRecordBasis(body));
    view.record.bases.push_back(std::move(b));
  }
  return std::move(view.record);
}

namespace {

Status IoError(const std::string& what, const std::string& path, int err) {
  return Internal(what + " " + path + ": " + std::strerror(err));
}

// pwrite until all of [p, p + n) is at `offset`.
Status WriteAt(int fd, const void* p, size_t n, uint64_t offset, const std::string& path) {
  const char* c = static_cast<const char*>(p);
  while (n > 0) {
    const ssize_t w = ::pwrite(fd, c, n, static_cast<off_t>(offset));
    if (w < 0) {
      if (errno == EINTR) continue;
      return IoError("cannot write", path, errno);
    }
    c += w;
    n -= static_cast<size_t>(w);
    offset += static_cast<uint64_t>(w);
  }
  return Status::Ok();
}

}  // namespace

struct RecordFileWriter::State {
  std::string path;
  int fd = -1;
  int freq_usage = 1;
  std::vector<std::vector<int32_t>> patches;
  std::vector<uint64_t> offsets;  // of each basis body in the file
  uint64_t size = 0;              // of the file, checksum included
  std::mutex mu;
  std::vector<uint8_t> written;  // guarded by mu

  ~State() {
    if (fd >= 0) ::close(fd);
  }
};

RecordFileWriter::RecordFileWriter(std::unique_ptr<State> state) : state_(std::move(state)) {}
RecordFileWriter::RecordFileWriter(RecordFileWriter&&) noexcept = default;
RecordFileWriter& RecordFileWriter::operator=(RecordFileWriter&&) noexcept = default;
RecordFileWriter::~RecordFileWriter() = default;

Result<RecordFileWriter> RecordFileWriter::Create(const std::string& path,
                                                  const EmbedRecord& layout) {
  PM_RETURN_IF_ERROR(layout.params.Validate().WithContext("record parameters"));
  auto state = std::make_unique<State>();
  state->path = path;
  state->freq_usage = layout.params.freq_usage;
  state->patches = layout.patches;
  Writer prefix;
  PutHeaderAndLayout(prefix, layout, /*with_bases=*/true);
  uint64_t offset = prefix.TakeBytes().size();
  for (const auto& patch : layout.patches) {
    state->offsets.push_back(offset);
    offset += BasisBodySize(patch.size(), patch.size() / static_cast<size_t>(state->freq_usage));
  }
  state->size = offset + kChecksumSize;
  state->written.assign(layout.patches.size(), 0);
  state->fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (state->fd < 0) return IoError("cannot create", path, errno);
  return RecordFileWriter(std::move(state));
}

Status RecordFileWriter::WriteBasis(size_t k, const PatchBasis& basis) {
  State& s = *state_;
  if (k >= s.patches.size()) {
    return InvalidArgument("basis of patch " + std::to_string(k) + " for a record of " +
                           std::to_string(s.patches.size()) + " patches");
  }
  const auto rows = static_cast<Eigen::Index>(s.patches[k].size());
  const Eigen::Index cols = rows / s.freq_usage;
  if (basis.vectors.rows() != rows || basis.vectors.cols() != cols ||
      basis.eigenvalues.size() != cols) {
    return InvalidArgument(
        "basis of patch " + std::to_string(k) + " is " + std::to_string(basis.vectors.rows()) +
        " x " + std::to_string(basis.vectors.cols()) + " with " +
        std::to_string(basis.eigenvalues.size()) + " eigenvalues, the layout needs " +
        std::to_string(rows) + " x " + std::to_string(cols));
  }
  // The body as PutBasis lays it out, written from the basis's own memory.
  const uint32_t head[3] = {static_cast<uint32_t>(rows), static_cast<uint32_t>(cols),
                            static_cast<uint32_t>(basis.null_dimension)};
  uint64_t at = s.offsets[k];
  PM_RETURN_IF_ERROR(WriteAt(s.fd, head, sizeof head, at, s.path));
  at += sizeof head;
  const size_t value_bytes = sizeof(double) * static_cast<size_t>(cols);
  if (value_bytes > 0)
    PM_RETURN_IF_ERROR(WriteAt(s.fd, basis.eigenvalues.data(), value_bytes, at, s.path));
  at += value_bytes;
  const size_t vector_bytes = sizeof(float) * static_cast<size_t>(basis.vectors.size());
  if (vector_bytes > 0)
    PM_RETURN_IF_ERROR(WriteAt(s.fd, basis.vectors.data(), vector_bytes, at, s.path));
  std::lock_guard<std::mutex> lock(s.mu);
  s.written[k] = 1;
  return Status::Ok();
}

Result<int64_t> RecordFileWriter::Finish(const EmbedRecord& record) {
  State& s = *state_;
  if (s.fd < 0) return FailedPrecondition("record " + s.path + " is already finished");
  if (record.patches != s.patches || record.params.freq_usage != s.freq_usage) {
    return FailedPrecondition("record " + s.path +
                              ": the patch layout differs from the one it was created for");
  }
  for (size_t k = 0; k < s.written.size(); ++k) {
    if (!s.written[k])
      return FailedPrecondition("record " + s.path + ": basis of patch " + std::to_string(k) +
                                " was never written");
  }
  Writer prefix;
  PutHeaderAndLayout(prefix, record, /*with_bases=*/true);
  const std::string head = prefix.TakeBytes();
  PM_RETURN_IF_ERROR(WriteAt(s.fd, head.data(), head.size(), 0, s.path));

  // The checksum in file order: the header from memory, the bases read back
  // (from the page cache: they were just written).
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  if (ctx == nullptr || EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) != 1) {
    EVP_MD_CTX_free(ctx);
    return Internal("cannot start SHA-256");
  }
  EVP_DigestUpdate(ctx, head.data(), head.size());
  std::vector<char> chunk(size_t{1} << 20);
  uint64_t at = head.size();
  const uint64_t end = s.size - kChecksumSize;
  Status status;
  while (at < end && status.ok()) {
    const size_t want = static_cast<size_t>(std::min<uint64_t>(chunk.size(), end - at));
    const ssize_t got = ::pread(s.fd, chunk.data(), want, static_cast<off_t>(at));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      status = got < 0 ? IoError("cannot read back", s.path, errno)
                       : Internal("record " + s.path + " is shorter than its layout");
      break;
    }
    EVP_DigestUpdate(ctx, chunk.data(), static_cast<size_t>(got));
    at += static_cast<uint64_t>(got);
  }
  unsigned char sum[kChecksumSize];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, sum, &len);
  EVP_MD_CTX_free(ctx);
  PM_RETURN_IF_ERROR(status);
  PM_RETURN_IF_ERROR(WriteAt(s.fd, sum, sizeof sum, end, s.path));
  const int fd = s.fd;
  s.fd = -1;
  if (::close(fd) != 0) return IoError("cannot close", s.path, errno);
  return static_cast<int64_t>(s.size);
}

std::string SerializeBasis(const PatchBasis& basis) {
  Writer w;
  w.Reserve(sizeof kBasisMagic + sizeof(uint32_t) +
            BasisBodySize(basis.vectors.rows(), basis.vectors.cols()) + kChecksumSize);
  w.PutBytes(kBasisMagic, sizeof kBasisMagic);
  w.Put<uint32_t>(kBasisFormatVersion);
  PutBasis(w, basis);
  return w.Finish();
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

std::string SerializeFeatures(const OriginalFeatures& features,
                              const GlobalRegistrationOptions& options) {
  const auto n = static_cast<uint64_t>(features.points.rows());
  Writer w;
  w.Reserve(108 + n * (3 * sizeof(double) + kFpfhBins * sizeof(float)) +
            12 * static_cast<uint64_t>(features.own_surface_offsets.rows()) + kChecksumSize);
  w.PutBytes(kFeaturesMagic, sizeof kFeaturesMagic);
  w.Put<uint32_t>(kFeaturesFormatVersion);
  w.Put<double>(options.voxel_fraction);
  w.Put<int32_t>(options.normal_neighbors);
  w.Put<double>(options.feature_radius_voxels);
  w.Put<double>(features.voxel);
  w.Put<double>(features.spacing);
  w.Put<uint64_t>(n);
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> points = features.points;
  w.PutBytes(points.data(), sizeof(double) * 3 * n);
  w.PutBytes(features.fpfh.data(), sizeof(float) * kFpfhBins * n);  // row-major already
  const auto r = static_cast<uint64_t>(features.own_surface_offsets.rows());
  w.Put<uint32_t>(r > 0 ? kOwnSurfaceRule : 0);
  w.Put<uint64_t>(r);
  const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> offsets =
      features.own_surface_offsets;
  w.PutBytes(offsets.data(), sizeof(float) * 3 * r);
  return w.Finish();
}

Result<OriginalFeatures> ParseFeatures(std::string_view bytes,
                                       const GlobalRegistrationOptions& options) {
  PM_ASSIGN_OR_RETURN(std::string_view body, VerifiedBody(bytes, kFeaturesMagic, "features"));
  Reader r(body, "features");
  uint32_t version = 0;
  PM_RETURN_IF_ERROR(r.Get(&version));
  if (version != 1 && version != kFeaturesFormatVersion) {
    return InvalidArgument("features format version " + std::to_string(version) +
                           " is not supported");
  }
  double voxel_fraction = 0, radius_voxels = 0;
  int32_t neighbors = 0;
  OriginalFeatures f;
  uint64_t n = 0;
  PM_RETURN_IF_ERROR(r.Get(&voxel_fraction));
  PM_RETURN_IF_ERROR(r.Get(&neighbors));
  PM_RETURN_IF_ERROR(r.Get(&radius_voxels));
  PM_RETURN_IF_ERROR(r.Get(&f.voxel));
  PM_RETURN_IF_ERROR(r.Get(&f.spacing));
  PM_RETURN_IF_ERROR(r.Get(&n));
  if (voxel_fraction != options.voxel_fraction || neighbors != options.normal_neighbors ||
      radius_voxels != options.feature_radius_voxels) {
    return FailedPrecondition("features were computed with voxel_fraction " +
                              FormatNumber(voxel_fraction) + ", normal_neighbors " +
                              std::to_string(neighbors) + ", feature_radius_voxels " +
                              FormatNumber(radius_voxels) + "; these options differ");
  }
  if (!(f.voxel > 0) || !(f.spacing > 0) || !std::isfinite(f.voxel) || !std::isfinite(f.spacing)) {
    return DataLoss("features have a non-positive voxel or spacing");
  }
  PM_RETURN_IF_ERROR(r.Need(3 * sizeof(double) + kFpfhBins * sizeof(float), n));
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> points(static_cast<Eigen::Index>(n), 3);
  PM_RETURN_IF_ERROR(r.GetBytes(points.data(), sizeof(double) * 3 * n));
  f.points = points;
  f.fpfh.resize(static_cast<Eigen::Index>(n), kFpfhBins);
  PM_RETURN_IF_ERROR(r.GetBytes(f.fpfh.data(), sizeof(float) * kFpfhBins * n));
  if (version >= 2) {
    uint32_t rule = 0;
    uint64_t rows = 0;
    PM_RETURN_IF_ERROR(r.Get(&rule));
    PM_RETURN_IF_ERROR(r.Get(&rows));
    if ((rule == 0) != (rows == 0)) {
      return DataLoss("features: own-surface rule " + std::to_string(rule) + " with " +
                      std::to_string(rows) + " offsets");
    }
    PM_RETURN_IF_ERROR(r.Need(3 * sizeof(float), rows));
    Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> offsets(
        static_cast<Eigen::Index>(rows), 3);
    PM_RETURN_IF_ERROR(r.GetBytes(offsets.data(), sizeof(float) * 3 * rows));
    if (!offsets.allFinite()) return DataLoss("features hold a non-finite own-surface offset");
    // Offsets made by other projection rules are not this build's reference:
    // dropped, so that Verify computes its own.
    if (rule == kOwnSurfaceRule) f.own_surface_offsets = offsets;
  }
  if (!r.done()) return DataLoss("features have trailing bytes");
  if (!f.points.allFinite() || !f.fpfh.allFinite()) {
    return DataLoss("features hold a non-finite value");
  }
  return f;
}

}  // namespace pointmark
