// Adds N copies of one source to a stopped server's escrow, quickly, for
// timing Trace over many copies (bench/trace_bench.sh; docs/performance.md).
//
//   copies_fill --data-dir DIR --asset ID [--master-key-file FILE]
//               [--copies 9998] [--batch 1000]
//
// Each new row is a copy of asset ID's source with a fresh nonce (OpenSSL's
// CSPRNG, as Embed draws it), its own recipient ("bench-N") and ID's key
// version and parameters, written through the escrow's own AssetStore, with
// one audit entry per transaction. Trace reads only the rows of a source's
// copies (their key version, parameters and nonce), so these cost it what real
// copies would; their marked-file and record names are ID's (this tool does not
// mark N clouds), so they are innocent copies for Trace and nothing else.
//
// Exit status: 0 on success, 1 on a storage error, 2 on usage errors.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>

#include "bench/bench_escrow.h"
#include "core/watermark_bits.h"

namespace {

using pointmark::Status;
namespace storage = pointmark::storage;

struct Args {
  std::string data_dir, master_key_file, asset;
  long copies = 9998, batch = 1000;
};

bool ParseArgs(int argc, char** argv, Args* a) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i], value = argv[i + 1];
    if (flag == "--data-dir") {
      a->data_dir = value;
    } else if (flag == "--master-key-file") {
      a->master_key_file = value;
    } else if (flag == "--asset") {
      a->asset = value;
    } else if (flag == "--copies") {
      a->copies = std::atol(value.c_str());
    } else if (flag == "--batch") {
      a->batch = std::atol(value.c_str());
    } else {
      return false;
    }
  }
  return argc % 2 == 1 && !a->data_dir.empty() && !a->asset.empty() && a->copies >= 1 &&
         a->batch >= 1;
}

int Fail(const Status& status) {
  std::cerr << "copies_fill: " << status.ToString() << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  if (!ParseArgs(argc, argv, &args)) {
    std::cerr << "usage: copies_fill --data-dir DIR --asset ID [--master-key-file FILE] "
                 "[--copies N] [--batch B]\n";
    return 2;
  }
  auto escrow = pointmark::bench::OpenBenchEscrow(args.data_dir, args.master_key_file);
  if (!escrow.ok()) return Fail(escrow.status());
  storage::Asset source;
  Status read = (*escrow)->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(source, tx.assets().Get(args.asset));
    return Status::Ok();
  });
  if (!read.ok()) return Fail(read);

  const auto start = std::chrono::steady_clock::now();
  long written = 0;
  while (written < args.copies) {
    const long n = std::min(args.batch, args.copies - written);
    Status s = (*escrow)->WithTransaction([&](storage::Tx& tx) -> Status {
      for (long i = 0; i < n; ++i) {
        storage::NewAsset copy = source;
        copy.external_id.reset();
        copy.recipient = "bench-" + std::to_string(written + i);
        copy.copy_nonce = pointmark::ToHex(pointmark::RandomCopyNonce());
        PM_RETURN_IF_ERROR(tx.assets().Create(copy).status());
      }
      return tx.audit()
          .Append({"bench", "Embed", source.id, "OK " + std::to_string(n) + " bench copies"})
          .status();
    });
    if (!s.ok()) return Fail(s);
    written += n;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("added %ld copies of %s's source in %.1f s\n", written, source.id.c_str(), seconds);
  return 0;
}
