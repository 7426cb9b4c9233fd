#include "server/refusal_audit.h"

#include <spdlog/spdlog.h>

namespace pointmark::server {

RefusalAuditor::RefusalAuditor(storage::Escrow* escrow, RefusalAuditOptions options)
    : escrow_(escrow), options_(std::move(options)) {
  if (!options_.now) options_.now = [] { return std::chrono::steady_clock::now(); };
}

RefusalAuditor::~RefusalAuditor() { Flush(); }

storage::AuditRecord RefusalAuditor::Summary(const Key& key, int64_t more) const {
  const auto seconds = std::chrono::duration_cast<std::chrono::seconds>(options_.window).count();
  return {std::get<0>(key), std::get<1>(key), "",
          std::get<2>(key) + " x" + std::to_string(more) + " more within " +
              std::to_string(seconds) + " s"};
}

void RefusalAuditor::Record(const std::string& caller, std::string_view rpc,
                            std::string_view code) {
  std::vector<storage::AuditRecord> out;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto now = options_.now();
    Key key{caller, std::string(rpc), std::string(code)};
    auto it = windows_.find(key);
    if (it != windows_.end() && now < it->second.end) {
      ++it->second.more;
      return;
    }
    if (it != windows_.end() && it->second.more > 0) out.push_back(Summary(key, it->second.more));
    out.push_back({caller, std::string(rpc), "", std::string(code)});
    windows_[key] = Window{now + options_.window, 0};
  }
  Write(out);
}

void RefusalAuditor::Flush() {
  std::vector<storage::AuditRecord> out;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto now = options_.now();
    for (auto it = windows_.begin(); it != windows_.end();) {
      if (it->second.more > 0) {
        out.push_back(Summary(it->first, it->second.more));
        it->second.more = 0;
      }
      it = now >= it->second.end ? windows_.erase(it) : std::next(it);
    }
  }
  Write(out);
}

void RefusalAuditor::Write(const std::vector<storage::AuditRecord>& records) {
  for (const storage::AuditRecord& r : records) {
    // The call has failed already, so a failure to record it is only logged.
    Status audited = escrow_->AppendAudit(r);
    if (!audited.ok()) spdlog::error("audit append failed: {}", audited.ToString().substr(0, 300));
  }
}

}  // namespace pointmark::server
