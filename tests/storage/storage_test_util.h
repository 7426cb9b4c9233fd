// Shared helpers of the storage tests: a temporary directory and file search.
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "storage/escrow.h"

namespace pointmark::storage::testing {

// A fresh directory under $TMPDIR (or /tmp), removed with its contents at scope end.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base != nullptr ? base : "/tmp") + "/pm_storage_XXXXXX";
    char* made = ::mkdtemp(tmpl.data());
    EXPECT_NE(made, nullptr);
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string Sub(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

inline std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

inline void WriteAll(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

// The database file and its WAL, concatenated: what an attacker with the files sees.
inline std::string DatabaseBytes(const std::string& db_path) {
  return ReadAll(db_path) + ReadAll(db_path + "-wal");
}

inline MasterKey TestMasterKey(char fill = 'k') {
  return *MasterKey::FromBytes(std::string(32, fill));
}

// A controllable clock: starts at 2024-01-01T00:00:00Z and advances 1 µs per reading.
struct FakeClock {
  std::shared_ptr<std::atomic<int64_t>> now =
      std::make_shared<std::atomic<int64_t>>(int64_t{1704067200} * 1000000);
  Clock AsClock() const {
    auto n = now;
    return [n] { return n->fetch_add(1); };
  }
  void Set(int64_t us) { now->store(us); }
  void Advance(int64_t us) { now->fetch_add(us); }
};

inline std::unique_ptr<Escrow> OpenEscrow(const std::string& dir, const FakeClock& clock,
                                          FileSystem* fs = nullptr,
                                          const MasterKey& key = TestMasterKey()) {
  EscrowOptions options;
  options.data_dir = dir;
  options.clock = clock.AsClock();
  options.fs = fs;
  Result<std::unique_ptr<Escrow>> e = Escrow::Open(options, key);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  return e.ok() ? std::move(e).value() : nullptr;
}

inline int64_t SystemNowMicrosForTest() { return SystemNowMicros(); }

// Rows of `table`, read in a read transaction; -1 (and a test failure) on error.
inline int64_t CountRows(Escrow& e, const std::string& table) {
  int64_t n = -1;
  Status s = e.WithReadTransaction([&](Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(n, tx.db().QueryInt64("SELECT COUNT(*) FROM " + table));
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return n;
}

// A 64-hex-char hash for test rows that do not need a real blob.
inline std::string FakeHash(int i) {
  char buf[65];
  std::snprintf(buf, sizeof buf, "%064x", i);
  return buf;
}

}  // namespace pointmark::storage::testing

#define PM_ASSERT_OK(expr)                       \
  do {                                           \
    const ::pointmark::Status pm_s_ = (expr);    \
    ASSERT_TRUE(pm_s_.ok()) << pm_s_.ToString(); \
  } while (0)
#define PM_EXPECT_OK(expr)                       \
  do {                                           \
    const ::pointmark::Status pm_s_ = (expr);    \
    EXPECT_TRUE(pm_s_.ok()) << pm_s_.ToString(); \
  } while (0)
