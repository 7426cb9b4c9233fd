#include "core/watermark_bits.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/rand.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "base/crc32.h"

namespace pointmark {
namespace {

template <size_t N>
std::array<uint8_t, N> Digest(const EVP_MD* md, std::string_view bytes) {
  std::array<uint8_t, N> out{};
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), out.data(), &len, md, nullptr);
  return out;
}

constexpr int64_t kMbig = 1000000000;
constexpr int64_t kMseed = 161803398;

}  // namespace

std::string_view PrngModeName(PrngMode mode) {
  return mode == PrngMode::kPaper ? "paper" : "keyed";
}

Result<PrngMode> ParsePrngMode(std::string_view name) {
  if (name == "keyed") return PrngMode::kKeyed;
  if (name == "paper") return PrngMode::kPaper;
  return InvalidArgument("unknown prng '" + std::string(name) + "': expected keyed or paper");
}

Sha1Digest Sha1(std::string_view bytes) { return Digest<20>(EVP_sha1(), bytes); }
Sha256Digest Sha256(std::string_view bytes) { return Digest<32>(EVP_sha256(), bytes); }

std::string ToHex(const uint8_t* data, size_t size) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out(2 * size, '0');
  for (size_t i = 0; i < size; ++i) {
    out[2 * i] = kDigits[data[i] >> 4];
    out[2 * i + 1] = kDigits[data[i] & 15];
  }
  return out;
}

std::string RandomBytes(size_t bytes) {
  std::string out(bytes, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(out.data()), static_cast<int>(bytes)) != 1) {
    // OpenSSL's CSPRNG only fails when it cannot be seeded: nothing safe to return.
    std::abort();
  }
  return out;
}

Ran3::Ran3(int64_t seed) {
  // Knuth's initialisation of the 55-entry table, then four warm-up rounds.
  int64_t mj = std::llabs(kMseed - std::llabs(seed)) % kMbig;
  ma_[55] = mj;
  int64_t mk = 1;
  for (int i = 1; i <= 54; ++i) {
    const int ii = (21 * i) % 55;
    ma_[ii] = mk;
    mk = mj - mk;
    if (mk < 0) mk += kMbig;
    mj = ma_[ii];
  }
  for (int k = 1; k <= 4; ++k) {
    for (int i = 1; i <= 55; ++i) {
      ma_[i] -= ma_[1 + (i + 30) % 55];
      if (ma_[i] < 0) ma_[i] += kMbig;
    }
  }
  inext_ = 0;
  inextp_ = 31;
}

double Ran3::Next() {
  if (++inext_ == 56) inext_ = 1;
  if (++inextp_ == 56) inextp_ = 1;
  int64_t mj = ma_[inext_] - ma_[inextp_];
  if (mj < 0) mj += kMbig;
  ma_[inext_] = mj;
  return static_cast<double>(mj) / static_cast<double>(kMbig);
}

std::string CanonicalFrameBytes(const PcaFrame& frame) {
  std::string out;
  char buf[40];
  auto append = [&](double v) {
    if (!out.empty()) out += ',';
    std::snprintf(buf, sizeof buf, "%.17g", v);
    out += buf;
  };
  for (int i = 0; i < 3; ++i) append(frame.eigenvalues(i));
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) append(frame.axes(r, c));
  return out;
}

Sha1Digest WatermarkHash(std::string_view key, const PcaFrame& frame) {
  std::string message(key);
  message += CanonicalFrameBytes(frame);
  return Sha1(message);
}

std::string CopyKey(std::string_view key, const CopyNonce& nonce) {
  std::string message = "pointmark copy";
  message.append(reinterpret_cast<const char*>(nonce.data()), nonce.size());
  uint8_t mac[32];
  unsigned int length = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()),
       reinterpret_cast<const uint8_t*>(message.data()), message.size(), mac, &length);
  return std::string(reinterpret_cast<const char*>(mac), length);
}

Sha1Digest WatermarkHash(std::string_view key, const PcaFrame& frame,
                         const std::optional<CopyNonce>& nonce) {
  if (!nonce) return WatermarkHash(key, frame);
  std::string copy_key = CopyKey(key, *nonce);
  const Sha1Digest hash = WatermarkHash(copy_key, frame);
  OPENSSL_cleanse(copy_key.data(), copy_key.size());
  return hash;
}

CopyNonce RandomCopyNonce() {
  const std::string bytes = RandomBytes(sizeof(CopyNonce));
  CopyNonce nonce{};
  std::copy(bytes.begin(), bytes.end(), nonce.begin());
  return nonce;
}

std::vector<uint8_t> WatermarkBits(const Sha1Digest& hash, int bits) {
  std::vector<uint8_t> w(static_cast<size_t>(bits));
  for (int i = 0; i < bits; ++i) w[i] = (hash[i / 8] >> (7 - i % 8)) & 1;
  return w;
}

std::vector<int8_t> ChipSigns(const Sha1Digest& hash, PrngMode mode, size_t patch, int m) {
  std::vector<int8_t> signs(static_cast<size_t>(m));
  if (mode == PrngMode::kPaper) {
    const std::string_view h(reinterpret_cast<const char*>(hash.data()), hash.size());
    Ran3 rng(-static_cast<int64_t>(Crc32(h)));
    for (int j = 0; j < m; ++j) signs[j] = rng.Next() < 0.5 ? -1 : 1;
    return signs;
  }
  uint8_t block[32];
  for (int j = 0; j < m; j += 256) {
    // Message: tag, patch index and block index, big-endian.
    std::string message = "pointmark signs";
    for (int s = 56; s >= 0; s -= 8)
      message += static_cast<char>((static_cast<uint64_t>(patch) >> s) & 0xff);
    for (int s = 24; s >= 0; s -= 8)
      message += static_cast<char>((static_cast<uint32_t>(j / 256) >> s) & 0xff);
    unsigned int len = 0;
    HMAC(EVP_sha256(), hash.data(), static_cast<int>(hash.size()),
         reinterpret_cast<const unsigned char*>(message.data()), message.size(), block, &len);
    for (int b = 0; b < 256 && j + b < m; ++b) {
      signs[j + b] = ((block[b / 8] >> (7 - b % 8)) & 1) ? 1 : -1;
    }
  }
  return signs;
}

}  // namespace pointmark
