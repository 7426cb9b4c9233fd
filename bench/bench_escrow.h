// Opening a stopped server's escrow from a benchmark tool (audit_fill,
// copies_fill): the master key is FILE, else $POINTMARK_MASTER_KEY, else
// DIR.master.key, as for `pointmark-server serve`.
#pragma once

#include <cstdlib>
#include <memory>
#include <string>

#include "storage/escrow.h"
#include "storage/master_key.h"

namespace pointmark::bench {

inline Result<std::unique_ptr<storage::Escrow>> OpenBenchEscrow(
    const std::string& data_dir, const std::string& master_key_file) {
  storage::MasterKeyOptions key_options;
  const char* env = std::getenv("POINTMARK_MASTER_KEY");
  if (!master_key_file.empty() || env == nullptr || *env == '\0') {
    key_options.file = master_key_file.empty() ? data_dir + ".master.key" : master_key_file;
  }
  PM_ASSIGN_OR_RETURN(storage::MasterKey master, storage::MasterKey::Load(key_options));
  storage::EscrowOptions options;
  options.data_dir = data_dir;
  return storage::Escrow::Open(options, master);
}

}  // namespace pointmark::bench
