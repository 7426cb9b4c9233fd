// Audits refused and failed calls of known callers without one fsync'd commit
// per call. A client retrying a forbidden call in a loop used to write one
// audit entry, and one commit, per attempt.
//
// Per (caller, rpc, status code): the first refusal in a window is written at
// once, as before ("PERMISSION_DENIED"); the others in that window are
// counted and written as one entry ("PERMISSION_DENIED x41 more within 60 s")
// when the window is flushed: by Flush (the server runs it once per window
// and at shutdown), or by the same key's next refusal after the window.
// Nothing is dropped; the number of entries per key is at most two per window.
//
// Thread safety: thread-safe. Audit writes happen outside the internal mutex.
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "storage/escrow.h"

namespace pointmark::server {

struct RefusalAuditOptions {
  // Length of a counting window. Default 60 s.
  std::chrono::milliseconds window{60'000};
  // The clock (tests pass a fake one). Default steady_clock::now.
  std::function<std::chrono::steady_clock::time_point()> now;
};

class RefusalAuditor {
 public:
  // `escrow` is not owned and must outlive this.
  RefusalAuditor(storage::Escrow* escrow, RefusalAuditOptions options = {});
  ~RefusalAuditor();  // flushes
  RefusalAuditor(const RefusalAuditor&) = delete;
  RefusalAuditor& operator=(const RefusalAuditor&) = delete;

  void Record(const std::string& caller, std::string_view rpc, std::string_view code);
  // Writes every pending count and forgets windows that have ended.
  void Flush();

 private:
  using Key = std::tuple<std::string, std::string, std::string>;  // caller, rpc, code
  struct Window {
    std::chrono::steady_clock::time_point end;
    int64_t more = 0;  // refusals after the first, not yet written
  };
  storage::AuditRecord Summary(const Key& key, int64_t more) const;
  void Write(const std::vector<storage::AuditRecord>& records);

  storage::Escrow* escrow_;
  RefusalAuditOptions options_;
  std::mutex mu_;
  std::map<Key, Window> windows_;
};

}  // namespace pointmark::server
