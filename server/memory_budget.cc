#include "server/memory_budget.h"

#include <string>

namespace pointmark::server {

MemoryBudget::Reservation::~Reservation() {
  if (bytes_ > 0) budget_->Give(bytes_);
}

Status MemoryBudget::Reservation::GrowTo(uint64_t total) {
  if (total <= bytes_) return Status::Ok();
  PM_RETURN_IF_ERROR(budget_->Take(total - bytes_));
  bytes_ = total;
  return Status::Ok();
}

uint64_t MemoryBudget::in_use() const {
  std::lock_guard<std::mutex> lock(mu_);
  return used_;
}

Status MemoryBudget::Take(uint64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  if (n > capacity_ - used_) {
    return ResourceExhausted("the server's upload memory budget (" + std::to_string(capacity_) +
                             " bytes, " + std::to_string(used_) +
                             " in use by other uploads) cannot hold " + std::to_string(n) +
                             " more bytes; retry later");
  }
  used_ += n;
  return Status::Ok();
}

void MemoryBudget::Give(uint64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  used_ -= n;
}

}  // namespace pointmark::server
