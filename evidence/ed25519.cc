#include "evidence/ed25519.h"

#include <openssl/bio.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rand.h>

#include <memory>

namespace pointmark::evidence {
namespace {

struct PkeyFree {
  void operator()(EVP_PKEY* p) const { EVP_PKEY_free(p); }
};
struct MdCtxFree {
  void operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }
};
struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
using Pkey = std::unique_ptr<EVP_PKEY, PkeyFree>;

const unsigned char* Bytes(std::string_view s) {
  return reinterpret_cast<const unsigned char*>(s.data());
}

Result<Pkey> PrivateKey(std::string_view seed) {
  if (seed.size() != kEd25519KeySize) {
    return InvalidArgument("an Ed25519 private key has 32 bytes, got " +
                           std::to_string(seed.size()));
  }
  Pkey key(EVP_PKEY_new_raw_private_key(EVP_PKEY_ED25519, nullptr, Bytes(seed), seed.size()));
  if (key == nullptr) return Internal("OpenSSL could not load an Ed25519 private key");
  return key;
}

Result<std::string> RawPublic(EVP_PKEY* key) {
  std::string out(kEd25519KeySize, '\0');
  size_t len = out.size();
  if (EVP_PKEY_get_raw_public_key(key, reinterpret_cast<unsigned char*>(out.data()), &len) != 1 ||
      len != kEd25519KeySize) {
    return Internal("OpenSSL could not export an Ed25519 public key");
  }
  return out;
}

}  // namespace

Ed25519KeyPair::~Ed25519KeyPair() { OPENSSL_cleanse(private_seed.data(), private_seed.size()); }

Result<Ed25519KeyPair> GenerateEd25519() {
  Ed25519KeyPair pair;
  pair.private_seed.assign(kEd25519KeySize, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(pair.private_seed.data()),
                 static_cast<int>(kEd25519KeySize)) != 1) {
    return Internal("OpenSSL's random generator is not seeded");
  }
  PM_ASSIGN_OR_RETURN(pair.public_key, Ed25519PublicKey(pair.private_seed));
  return pair;
}

Result<std::string> Ed25519PublicKey(std::string_view private_seed) {
  PM_ASSIGN_OR_RETURN(Pkey key, PrivateKey(private_seed));
  return RawPublic(key.get());
}

Result<std::string> Ed25519Sign(std::string_view private_seed, std::string_view message) {
  PM_ASSIGN_OR_RETURN(Pkey key, PrivateKey(private_seed));
  std::unique_ptr<EVP_MD_CTX, MdCtxFree> ctx(EVP_MD_CTX_new());
  std::string sig(kEd25519SignatureSize, '\0');
  size_t len = sig.size();
  // Ed25519 hashes internally: no digest, one-shot (RFC 8032 "PureEdDSA").
  if (ctx == nullptr || EVP_DigestSignInit(ctx.get(), nullptr, nullptr, nullptr, key.get()) != 1 ||
      EVP_DigestSign(ctx.get(), reinterpret_cast<unsigned char*>(sig.data()), &len, Bytes(message),
                     message.size()) != 1 ||
      len != kEd25519SignatureSize) {
    return Internal("OpenSSL could not make an Ed25519 signature");
  }
  return sig;
}

bool Ed25519Verify(std::string_view public_key, std::string_view message,
                   std::string_view signature) {
  if (public_key.size() != kEd25519KeySize || signature.size() != kEd25519SignatureSize) {
    return false;
  }
  Pkey key(
      EVP_PKEY_new_raw_public_key(EVP_PKEY_ED25519, nullptr, Bytes(public_key), public_key.size()));
  std::unique_ptr<EVP_MD_CTX, MdCtxFree> ctx(EVP_MD_CTX_new());
  if (key == nullptr || ctx == nullptr ||
      EVP_DigestVerifyInit(ctx.get(), nullptr, nullptr, nullptr, key.get()) != 1) {
    return false;
  }
  return EVP_DigestVerify(ctx.get(), Bytes(signature), signature.size(), Bytes(message),
                          message.size()) == 1;
}

Result<std::string> Ed25519PublicKeyToPem(std::string_view public_key) {
  if (public_key.size() != kEd25519KeySize) {
    return InvalidArgument("an Ed25519 public key has 32 bytes, got " +
                           std::to_string(public_key.size()));
  }
  Pkey key(
      EVP_PKEY_new_raw_public_key(EVP_PKEY_ED25519, nullptr, Bytes(public_key), public_key.size()));
  std::unique_ptr<BIO, BioFree> bio(BIO_new(BIO_s_mem()));
  if (key == nullptr || bio == nullptr || PEM_write_bio_PUBKEY(bio.get(), key.get()) != 1) {
    return Internal("OpenSSL could not write the public key as PEM");
  }
  char* data = nullptr;
  const long n = BIO_get_mem_data(bio.get(), &data);
  return std::string(data, static_cast<size_t>(n));
}

Result<std::string> Ed25519PublicKeyFromPem(std::string_view pem) {
  if (pem.size() > 64 * 1024) return InvalidArgument("public key file: larger than 64 KiB");
  std::unique_ptr<BIO, BioFree> bio(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
  Pkey key(bio == nullptr ? nullptr : PEM_read_bio_PUBKEY(bio.get(), nullptr, nullptr, nullptr));
  if (key == nullptr) return InvalidArgument("public key file: not a PEM public key");
  if (EVP_PKEY_get_id(key.get()) != EVP_PKEY_ED25519) {
    return InvalidArgument("public key file: not an Ed25519 key");
  }
  return RawPublic(key.get());
}

std::string Sha256Hex(std::string_view data) {
  unsigned char digest[32];
  unsigned int len = 0;
  EVP_Digest(data.data(), data.size(), digest, &len, EVP_sha256(), nullptr);
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

}  // namespace pointmark::evidence
