// Options shared by the service classes (EmbedService, VerifyService, ...).
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/watermark_bits.h"

namespace pointmark::server {

struct ServiceOptions {
  // Clouds with more points are refused with kResourceExhausted. Default 5,000,000.
  int64_t max_points = 5'000'000;
  // Threads each core Embed/Verify call may use. Default 0 = number of cores.
  int core_threads = 0;
  // The key Embed uses when the request names none. Default "default".
  std::string default_key_name = "default";
  // Bytes the eigenvector cache may hold, over all assets (docs/storage.md,
  // "Cache budget"). -1 (the default): no limit, every basis is kept. 0: no
  // cache; Embed keeps only the eigenvalues and every Verify recomputes the
  // bases it needs, checked against them. N > 0: after each Embed and Verify,
  // the least recently used assets' caches are dropped until N bytes are
  // left; a Verify that misses recomputes and caches again.
  int64_t basis_cache_budget_bytes = -1;
  // List calls return at most this many items per page. Default 500.
  int max_page_size = 500;
  // Whether Embed accepts params.prng = "paper" (RAN3 seeded by a 32-bit
  // CRC: 2^32 seeds, so the chips can be searched for without the key).
  // Default false: kFailedPrecondition; the operator enables it for
  // reproducing the paper. Verify of assets embedded so stays possible.
  bool allow_paper_prng = false;
  // Draws each Embed's copy nonce. Default (empty): RandomCopyNonce, a fresh
  // CSPRNG draw. Tests that count storage operations set a fixed sequence:
  // a copy's bytes, and so its blob names, follow from its nonce.
  std::function<CopyNonce()> copy_nonce;
};

}  // namespace pointmark::server
