// CRC-32 (ISO 3309, the polynomial of zlib, PNG and gzip): the checksum that
// closes every binary format of the project (docs/record-format.md) and seeds
// the paper's generator from a key digest. Not a cryptographic hash.
//
// Thread safety: reentrant.
#pragma once

#include <cstdint>
#include <string_view>

namespace pointmark {

// The CRC-32 of `bytes`, of any length (zlib's crc32, fed in pieces that fit
// its 32-bit lengths). Crc32("123456789") == 0xCBF43926.
uint32_t Crc32(std::string_view bytes);

}  // namespace pointmark
