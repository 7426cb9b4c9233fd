// LZF block compression (the codec of PCD's binary_compressed data), wrapping
// Debian's liblzf (Marc Lehmann's reference implementation, built with input
// checking) so that no caller handles raw buffers or errno.
//
// Decompression is safe on untrusted input: sizes are checked before anything
// is allocated, and corrupt streams are reported, never read or written past.
// Thread safe (no shared state).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark {

// No LZF stream expands more than this: the longest back-reference is 3 bytes
// for 264 output bytes. Lets a declared size be refused before allocating.
inline constexpr size_t kLzfMaxExpansion = 88;

// Exactly `size` bytes decoded from `compressed`. InvalidArgument when the
// stream is corrupt, decodes to a different size, or `size` exceeds what
// `compressed` could possibly hold (kLzfMaxExpansion) or 4 GiB - 1.
Result<std::string> LzfDecompress(std::string_view compressed, size_t size);

// `data` compressed; never fails for inputs below 4 GiB (incompressible data is
// stored as literal runs, a few percent larger than the input).
Result<std::string> LzfCompress(std::string_view data);

}  // namespace pointmark
