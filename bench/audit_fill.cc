// Fills an escrow's audit log with N entries, quickly, for timing
// VerifyAuditLog on a big log (bench/load_test.sh; docs/load.md).
//
//   audit_fill --data-dir DIR [--master-key-file FILE] [--entries 1000000]
//              [--batch 10000] [--verify]
//
// The server must not be running (the data dir is locked while it runs). The
// master key is FILE, else $POINTMARK_MASTER_KEY, else DIR.master.key, as for
// `pointmark-server serve`. Entries are appended through the escrow's own
// AuditLog (Escrow::WithTransaction + Tx::audit().Append), `batch` per
// transaction: each one is chained and MAC'ed exactly as the server's, so the
// result is a genuine chain that VerifyAuditLog must walk and check. They
// look like a busy server's: caller "bench", RPCs cycling through Verify,
// Embed, ListAssets and GetClaim, an object id per entry, result "OK".
// With --verify, the chain is then verified in this process (Escrow's
// VerifyAuditLog, no gRPC) and the time printed.
//
// Prints one line per phase (entries, seconds, entries per second).
// Exit status: 0 on success, 1 on a storage error or a broken chain, 2 on usage errors.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include "bench/bench_escrow.h"

namespace {

using pointmark::Status;
namespace storage = pointmark::storage;

struct Args {
  std::string data_dir, master_key_file;
  long entries = 1'000'000, batch = 10'000;
  bool verify = false;
};

bool ParseArgs(int argc, char** argv, Args* a) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--verify") {
      a->verify = true;
      continue;
    }
    if (i + 1 >= argc) return false;
    const std::string value = argv[++i];
    if (flag == "--data-dir") {
      a->data_dir = value;
    } else if (flag == "--master-key-file") {
      a->master_key_file = value;
    } else if (flag == "--entries") {
      a->entries = std::atol(value.c_str());
    } else if (flag == "--batch") {
      a->batch = std::atol(value.c_str());
    } else {
      return false;
    }
  }
  return !a->data_dir.empty() && a->entries >= 1 && a->batch >= 1;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

int Fail(const Status& status) {
  std::cerr << "audit_fill: " << status.ToString() << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!ParseArgs(argc, argv, &args)) {
    std::cerr << "usage: audit_fill --data-dir DIR [--master-key-file FILE] [--entries N] "
                 "[--batch B] [--verify]\n";
    return 2;
  }
  auto escrow = pointmark::bench::OpenBenchEscrow(args.data_dir, args.master_key_file);
  if (!escrow.ok()) return Fail(escrow.status());

  static const char* kRpcs[] = {"Verify", "Embed", "ListAssets", "GetClaim"};
  const auto start = std::chrono::steady_clock::now();
  long written = 0;
  char object[32];
  while (written < args.entries) {
    const long n = std::min(args.batch, args.entries - written);
    Status s = (*escrow)->WithTransaction([&](storage::Tx& tx) -> Status {
      for (long i = 0; i < n; ++i) {
        const long k = written + i;
        std::snprintf(object, sizeof object, "ast_%016lx", static_cast<unsigned long>(k));
        PM_RETURN_IF_ERROR(tx.audit().Append({"bench", kRpcs[k % 4], object, "OK"}).status());
      }
      return Status::Ok();
    });
    if (!s.ok()) return Fail(s);
    written += n;
  }
  const double fill_s = SecondsSince(start);
  std::printf("appended %ld entries in %.1f s (%.0f entries/s, %ld per transaction)\n", written,
              fill_s, static_cast<double>(written) / fill_s, args.batch);

  if (args.verify) {
    const auto verify_start = std::chrono::steady_clock::now();
    auto verified = (*escrow)->VerifyAuditLog();
    if (!verified.ok()) return Fail(verified.status());
    const double verify_s = SecondsSince(verify_start);
    std::printf("verified %lld entries in %.2f s in process: %s\n",
                static_cast<long long>(verified->entries_checked), verify_s,
                verified->ok ? "ok" : ("BROKEN: " + verified->reason).c_str());
    if (!verified->ok) return 1;
  }
  return 0;
}
