// Crash loop (issue 14): SIGKILLs the real pointmark-server at random moments
// while clients embed, verify, create tokens, rotate keys, collect garbage and
// verify the audit log over gRPC; restarts it on the same data dir and checks
// the escrow after every kill. A campaign with a summary, not a GoogleTest
// suite (it links gtest only for server_process.h's checks):
//
//   crash_loop --kills N [--seed S] [--work-dir DIR] [--clients C]
//              [--min-delay-ms MS] [--max-delay-ms MS] [--sample K] [--keep]
//              [--sabotage blob|row|audit|token|gc] [--backend sqlite|postgresql]
//
// Half the kills land at a uniformly random moment of the load, half inside a
// call of one kind (see Aim). After each kill, with the server dead:
// PRAGMA integrity_check and foreign_key_check on a read-only connection;
// every blob the rows name is on disk and hashes to its name; every asset id a
// client saw is still a row. Then every blob and temp file is aged past the
// grace period, so that what a killed call left behind is an old orphan.
// After the restart: the audit chain verifies against the highest head a
// client saw (so the head never moves back); every acknowledged asset is
// listed; acknowledged embeds verify "present"; acknowledged tokens
// authenticate and key versions are listed; on about half the rounds a gc,
// after which no orphan or temp file older than the grace period may remain
// (on the others the old orphans are left to the next load's gc calls, which
// the next kill may interrupt). --sabotage breaks the escrow once, to show
// that the matching check fails. --backend postgresql runs the same campaign
// with the rows in a PostgreSQL it starts (initdb, pg_ctl); the integrity
// checks are then PostgreSQL's own, and every other check is the same.
//
// Exit 0 when every invariant held after every kill, 1 on the first round with
// a violation (named with its kill number; the work dir is kept), 2 on usage.
#include <grpcpp/grpcpp.h>
#include <sqlite3.h>
#include <stdlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "pointmark/v1/admin.grpc.pb.h"
#include "pointmark/v1/watermark.grpc.pb.h"
#include "server_process.h"
#include "server_test_util.h"
#include "storage/crypto.h"
#include "storage/database.h"
#include "storage/testing/postgres_server.h"

namespace pointmark::server {
namespace {

namespace pb = ::pointmark::v1;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using testing::Context;
using testing::ServerProcess;

constexpr size_t kChunk = 64 << 10;  // several messages per upload: kills land mid-upload too
constexpr int kDeadlineSeconds = 120;

enum class Op { kEmbed, kVerify, kToken, kRotate, kGc, kAudit };
constexpr int kOps = 6;
// How often each client picks each operation, relatively.
constexpr int kOpWeights[kOps] = {4, 3, 1, 1, 1, 1};

const char* OpName(Op op) {
  switch (op) {
    case Op::kEmbed:
      return "embed";
    case Op::kVerify:
      return "verify";
    case Op::kToken:
      return "tokens create";
    case Op::kRotate:
      return "keys rotate";
    case Op::kGc:
      return "gc";
    case Op::kAudit:
      return "audit verify";
  }
  return "?";
}

// Where a round's kill is aimed. Calls that commit in a few milliseconds are
// rarely in flight at a uniformly random moment, so half the kills wait for
// one to start and land a random fraction of its usual duration into it.
enum class Aim { kAnywhere, kToken, kRotate, kGc, kEmbedStore };
constexpr int kAims = 5;

const char* AimName(Aim aim) {
  switch (aim) {
    case Aim::kAnywhere:
      return "anywhere";
    case Aim::kToken:
      return "tokens create";
    case Aim::kRotate:
      return "keys rotate";
    case Aim::kGc:
      return "gc";
    case Aim::kEmbedStore:
      return "embed store+commit";
  }
  return "?";
}

enum class Invariant { kIntegrity, kBlobs, kAudit, kEmbeds, kGc, kAcks, kRestart, kCalls };
constexpr int kInvariants = 8;

const char* InvariantName(Invariant i) {
  switch (i) {
    case Invariant::kIntegrity:
      return "1 integrity_check ok, no foreign key violation";
    case Invariant::kBlobs:
      return "2 referenced blobs present, hash = name";
    case Invariant::kAudit:
      return "3 audit chain verifies, head never moves back";
    case Invariant::kEmbeds:
      return "4 acknowledged embeds listed, verify present";
    case Invariant::kGc:
      return "5 after gc no orphan older than grace";
    case Invariant::kAcks:
      return "6 acknowledged tokens and key versions survive";
    case Invariant::kRestart:
      return "restart: serving again";
    case Invariant::kCalls:
      return "no call fails before the kill";
  }
  return "?";
}

struct Options {
  int kills = 20;
  uint64_t seed = 1;
  std::string work_dir;  // default: a new directory under $TMPDIR
  int clients = 3;
  int min_delay_ms = 20;
  int max_delay_ms = 2500;
  int sample = 3;  // older embeds (and tokens, blobs x 8) re-checked per round
  bool keep = false;
  // Breaks the escrow once, to show a check fails: blob, row, audit, token, gc.
  std::string sabotage;
  // "sqlite" (the default) or "postgresql": the escrow's rows in a PostgreSQL
  // the campaign starts (storage/testing/postgres_server.h); the server gets
  // --database, and the checks read the rows there.
  std::string backend = "sqlite";
  std::string database;  // the PostgreSQL URL, set by main
};

constexpr const char* kUsage =
    "usage: crash_loop --kills N [--seed S] [--work-dir DIR] [--clients C]\n"
    "                  [--min-delay-ms MS] [--max-delay-ms MS] [--sample K] [--keep]\n"
    "                  [--sabotage blob|row|audit|token|gc] [--backend sqlite|postgresql]\n";

bool ParseOptions(int argc, char** argv, Options* out) {
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--keep") {
      out->keep = true;
      continue;
    }
    if (i + 1 >= argc) return false;
    const std::string value = argv[++i];
    char* end = nullptr;
    const unsigned long long n = std::strtoull(value.c_str(), &end, 10);
    const bool number = !value.empty() && *end == '\0';
    if (flag == "--work-dir") {
      out->work_dir = value;
    } else if (flag == "--backend") {
      out->backend = value;
      if (value != "sqlite" && value != "postgresql") return false;
    } else if (flag == "--sabotage") {
      out->sabotage = value;
      static const std::set<std::string> kinds = {"blob", "row", "audit", "token", "gc"};
      if (!kinds.count(value)) return false;
    } else if (!number) {
      return false;
    } else if (flag == "--kills") {
      out->kills = static_cast<int>(n);
    } else if (flag == "--seed") {
      out->seed = n;
    } else if (flag == "--clients") {
      out->clients = static_cast<int>(n);
    } else if (flag == "--min-delay-ms") {
      out->min_delay_ms = static_cast<int>(n);
    } else if (flag == "--max-delay-ms") {
      out->max_delay_ms = static_cast<int>(n);
    } else if (flag == "--sample") {
      out->sample = static_cast<int>(n);
    } else {
      return false;
    }
  }
  return out->kills >= 1 && out->clients >= 1 && out->min_delay_ms <= out->max_delay_ms;
}

// ------------------------------------------------------------------ ledger

struct AckedEmbed {
  std::string asset_id;
  std::string marked_sha256;
  std::string marked_path;  // the marked cloud as the client received it
  bool checked = false;     // verified after a restart at least once
};

// An Embed whose outcome the client does not know; retried with the same
// external id and bytes, as a pipeline would.
struct PendingEmbed {
  uint32_t seed = 0;
  int points = 0;
  std::string asset_id;  // from a result message that came before the call failed
};

struct AckedToken {
  std::string id;
  std::string secret;
  bool checked = false;
};

struct AuditAnchor {
  uint64_t seq = 0;
  std::string hash;
  std::string Text() const { return seq == 0 ? "" : std::to_string(seq) + ":" + hash; }
};

// What the clients saw acknowledged. Guarded by mu.
struct Ledger {
  std::mutex mu;
  std::vector<AckedEmbed> embeds;
  std::set<std::string> embed_ids;
  // Every asset id a client saw: the server sends it only after the commit.
  std::set<std::string> committed;
  std::map<std::string, PendingEmbed> pending;  // by external id
  std::vector<AckedToken> tokens;
  uint32_t key_version = 0;  // highest acknowledged version of "default"
  AuditAnchor head;          // highest head an acknowledged call returned
  int retries_reused = 0;
  int retries_created = 0;
};

// One call of one client in one round.
struct OpRecord {
  Op op = Op::kEmbed;
  Clock::time_point start;
  Clock::time_point end;
  grpc::Status status;
  std::string stage;  // embed: the last step seen when the call ended
  // The span an aimed kill targets: the whole call, or for an embed from its
  // "store" progress to its result.
  Clock::time_point aim_point;
  Clock::time_point aim_done;
};

OpRecord StartRecord(Op op) {
  OpRecord rec;
  rec.op = op;
  rec.start = Clock::now();
  return rec;
}

struct InvariantTally {
  long checks = 0;
  long violations = 0;
};

// ---------------------------------------------------------------- helpers

// The server this process started last, so that a SIGTERM or SIGINT (a ctest
// timeout, Ctrl-C) does not leave it running.
std::atomic<pid_t> g_server_pid{-1};

void KillServerAndExit(int sig) {
  const pid_t pid = g_server_pid.load();
  if (pid > 0) kill(pid, SIGKILL);
  _exit(128 + sig);
}

std::string BlobPath(const std::string& blobs, const std::string& hash) {
  return blobs + "/" + hash.substr(0, 2) + "/" + hash.substr(2);
}

std::string HashOfFile(const std::string& path) {
  return storage::Sha256Hex(testing::ReadWholeFile(path));
}

// Every blob file under `blobs` by hash, and the temp files, with mtimes.
struct DiskBlobs {
  std::map<std::string, fs::file_time_type> blobs;
  std::map<std::string, fs::file_time_type> temps;  // by path
};

DiskBlobs ListDiskBlobs(const std::string& blobs) {
  DiskBlobs out;
  std::error_code ec;
  for (const auto& dir : fs::directory_iterator(blobs, ec)) {
    const std::string name = dir.path().filename().string();
    if (!dir.is_directory(ec)) continue;
    for (const auto& file : fs::directory_iterator(dir.path(), ec)) {
      const fs::file_time_type mtime = fs::last_write_time(file.path(), ec);
      if (name == "tmp") {
        out.temps[file.path().string()] = mtime;
      } else if (name.size() == 2) {
        out.blobs[name + file.path().filename().string()] = mtime;
      }
    }
  }
  return out;
}

// A read-only connection to the escrow's rows. SQLite: escrow.db, opened
// read-only, so it never writes or checkpoints and the server's own recovery
// on restart sees the files as the kill left them. PostgreSQL: a read-only
// session on the campaign's database.
class ReadOnlyDb {
 public:
  ReadOnlyDb(const std::string& data_dir, const std::string& database) {
    if (!database.empty()) {
      Result<storage::Database> pg = storage::Database::OpenPostgres(database);
      if (pg.ok()) {
        pg_.emplace(std::move(pg).value());
        if (Status s = pg_->SetQueryOnly(true); !s.ok()) error_ = s.ToString();
      } else {
        error_ = pg.status().ToString();
      }
      return;
    }
    const std::string path = data_dir + "/escrow.db";
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      error_ = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
    } else {
      sqlite3_busy_timeout(db_, 5000);
    }
  }
  ~ReadOnlyDb() { sqlite3_close_v2(db_); }
  ReadOnlyDb(const ReadOnlyDb&) = delete;
  ReadOnlyDb& operator=(const ReadOnlyDb&) = delete;

  bool postgres() const { return pg_.has_value(); }

  // Every row of `sql` as text columns; false with error() on failure.
  bool Query(const std::string& sql, std::vector<std::vector<std::string>>* rows) {
    rows->clear();
    if (!error_.empty()) return false;
    if (pg_) return QueryPostgres(sql, rows);
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) {
      error_ = sqlite3_errmsg(db_);
      return false;
    }
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
      std::vector<std::string>& row = rows->emplace_back();
      for (int c = 0; c < sqlite3_column_count(st); ++c) {
        const unsigned char* text = sqlite3_column_text(st, c);
        row.emplace_back(text != nullptr ? reinterpret_cast<const char*>(text) : "");
      }
    }
    if (rc != SQLITE_DONE) error_ = sqlite3_errmsg(db_);
    sqlite3_finalize(st);
    return error_.empty();
  }
  const std::string& error() const { return error_; }

 private:
  bool QueryPostgres(const std::string& sql, std::vector<std::vector<std::string>>* rows) {
    Result<storage::Statement> st = pg_->Prepare(sql);
    if (!st.ok()) {
      error_ = st.status().ToString();
      return false;
    }
    while (true) {
      Result<bool> row = st->Step();
      if (!row.ok()) {
        error_ = row.status().ToString();
        return false;
      }
      if (!*row) return true;
      std::vector<std::string>& out = rows->emplace_back();
      for (int c = 0; c < st->ColumnCount(); ++c) out.push_back(st->ColumnText(c));
    }
  }

  sqlite3* db_ = nullptr;
  std::optional<storage::Database> pg_;
  std::string error_;
};

// The blobs the rows name: the same union the server's GC keeps.
constexpr const char* kReferencedBlobsSql =
    "SELECT original_blob FROM assets UNION SELECT marked_blob FROM assets "
    "UNION SELECT record_blob FROM assets UNION SELECT blob_hash FROM asset_patch_cache "
    "UNION SELECT blob_hash FROM asset_derived";

std::string CloudBytes(uint32_t seed, int points) {
  return testing::SmoothSurfacePly(points, seed, (seed % 17) * 0.37);
}

// The header, then the bytes in kChunk messages; false once the stream broke.
template <typename Request, typename Stream, typename Header>
bool WriteUpload(Stream* stream, const Header& header, const std::string& bytes) {
  Request first;
  *first.mutable_header() = header;
  if (!stream->Write(first)) return false;
  for (size_t off = 0; off < bytes.size(); off += kChunk) {
    Request chunk;
    chunk.mutable_chunk()->set_data(bytes.substr(off, kChunk));
    if (!stream->Write(chunk)) return false;
  }
  return stream->WritesDone();
}

struct VerifyOutcome {
  grpc::Status status;
  pb::VerifyReport report;
};

// Verify of a marked copy exactly as received: no registration needed.
VerifyOutcome VerifyMarked(pb::WatermarkService::Stub& stub, const std::string& token,
                           const AckedEmbed& embed) {
  VerifyOutcome out;
  const std::string bytes = testing::ReadWholeFile(embed.marked_path);
  pb::VerifyHeader header;
  header.set_asset_id(embed.asset_id);
  header.set_name("crash-loop-suspect.ply");
  header.set_size_bytes(bytes.size());
  header.set_registration("none");
  auto ctx = Context(token, kDeadlineSeconds);
  auto stream = stub.Verify(ctx.get());
  WriteUpload<pb::VerifyRequest>(stream.get(), header, bytes);
  pb::VerifyResponse response;
  while (stream->Read(&response)) {
    if (response.has_report()) out.report = response.report();
  }
  out.status = stream->Finish();
  return out;
}

// ---------------------------------------------------------------- campaign

class Campaign {
 public:
  explicit Campaign(Options options)
      : options_(std::move(options)),
        rng_(options_.seed),
        data_dir_(options_.work_dir + "/data"),
        blobs_dir_(data_dir_ + "/blobs"),
        marked_dir_(options_.work_dir + "/marked"),
        server_(data_dir_) {}

  int Run();

 private:
  std::vector<std::string> ServeFlags() const {
    std::vector<std::string> flags = {"--gc-interval-seconds", "0"};
    if (!options_.database.empty()) {
      flags.push_back("--database");
      flags.push_back(options_.database);
    }
    return flags;
  }
  bool Setup();
  void RunRound(int kill);
  void RunClient(int kill, int index, std::shared_ptr<grpc::Channel> channel,
                 std::atomic<bool>* stop, std::vector<OpRecord>* records);
  Op PickOp(std::mt19937_64& rng);
  OpRecord Embed(pb::WatermarkService::Stub& stub, std::mt19937_64& rng, int kill, int index,
                 int n);
  OpRecord Verify(pb::WatermarkService::Stub& stub, std::mt19937_64& rng, int kill);
  OpRecord CreateToken(pb::TokenService::Stub& stub, int kill, int index, int n);
  OpRecord RotateKey(pb::KeyService::Stub& stub);
  OpRecord CollectGarbage(pb::MaintenanceService::Stub& stub);
  OpRecord VerifyAudit(pb::ClaimService::Stub& stub, int kill);
  void Arrive(Aim aim, OpRecord* rec);
  Aim PickAim();
  void WaitForAim(Aim aim);
  void TallyKill(int kill, Aim aim, Clock::time_point kill_time,
                 const std::vector<OpRecord>& records, int into_ms);

  void CheckWhileDown(int kill, bool all);
  void CheckDatabase(int kill, ReadOnlyDb& db);
  void CheckBlobs(int kill, ReadOnlyDb& db, bool all);
  void CheckCommittedRows(int kill, ReadOnlyDb& db);
  void AgeBlobFiles(ReadOnlyDb& db);
  bool Restart(int kill);
  void KillDuringStartup();
  void CheckAfterRestart(int kill, bool all, bool gc);
  void CheckAuditChain(int kill);
  void CheckAssetsListed(int kill);
  void CheckEmbedsVerify(int kill, bool all);
  void CheckTokensAndKeys(int kill, bool all);
  void CheckGarbageCollected(int kill);
  bool CanSabotage();
  void Sabotage();
  void PlantOldOrphan();

  void Expect(Invariant inv, bool ok, int kill, const std::string& what);
  bool Violated() const { return !violations_.empty(); }
  void PrintSummary(double wall_seconds) const;
  std::vector<size_t> Sample(size_t size, const std::vector<size_t>& exclude_checked);

  Options options_;
  std::mt19937_64 rng_;  // the main thread's: delays, samples, gc rounds
  std::string data_dir_;
  std::string blobs_dir_;
  std::string marked_dir_;
  ServerProcess server_;
  std::string admin_;
  std::string pipeline_;
  std::string legal_;
  Ledger ledger_;
  int64_t grace_seconds_ = -1;  // from the server's gc answers

  std::mutex tally_mu_;  // clients record violations too
  InvariantTally invariants_[kInvariants];
  std::vector<std::string> violations_;
  std::set<std::string> hashed_;  // referenced blobs whose hash was checked once

  std::mutex aim_mu_;
  std::condition_variable aim_cv_;
  Aim armed_ = Aim::kAnywhere;  // kAnywhere: not armed
  bool aim_arrived_ = false;

  bool sabotaged_ = false;
  bool plant_orphan_ = false;  // --sabotage gc, at the next checked gc

  // Summary counters.
  long started_[kOps] = {};
  long ok_[kOps] = {};
  long cut_[kOps] = {};         // in flight at the kill and failed
  long kills_with_[kOps] = {};  // kills that found >= 1 in flight
  long kills_idle_ = 0;         // kills with nothing in flight
  std::map<std::string, long> embed_stage_at_kill_;
  long orphans_aged_ = 0;
  long temps_aged_ = 0;
  long gc_removed_blobs_ = 0;
  long gc_removed_temps_ = 0;
  long gc_checks_ = 0;
  long blobs_hashed_ = 0;
  long embeds_verified_ = 0;
  long delay_total_ms_ = 0;
  double restart_ms_sum_ = 0;
  long restarts_ = 0;
  long startup_kills_ = 0;
  long startup_kills_before_listening_ = 0;
  long aimed_[kAims] = {};
  long aim_hits_[kAims] = {};       // the aimed call was in flight at the kill
  double span_sum_ms_[kAims] = {};  // aim_done - aim_point of completed calls
  long span_n_[kAims] = {};
  int kills_done_ = 0;
};

void Campaign::Expect(Invariant inv, bool ok, int kill, const std::string& what) {
  std::lock_guard lock(tally_mu_);
  InvariantTally& t = invariants_[static_cast<int>(inv)];
  ++t.checks;
  if (ok) return;
  ++t.violations;
  violations_.push_back("kill " + std::to_string(kill) + ": invariant '" + InvariantName(inv) +
                        "' violated: " + what);
}

// `sample` random indexes in [0, size) that are not in `exclude`.
std::vector<size_t> Campaign::Sample(size_t size, const std::vector<size_t>& exclude) {
  std::vector<size_t> candidates;
  std::set<size_t> skip(exclude.begin(), exclude.end());
  for (size_t i = 0; i < size; ++i) {
    if (!skip.count(i)) candidates.push_back(i);
  }
  std::shuffle(candidates.begin(), candidates.end(), rng_);
  candidates.resize(std::min(candidates.size(), static_cast<size_t>(options_.sample)));
  return candidates;
}

bool Campaign::Setup() {
  std::error_code ec;
  fs::create_directories(marked_dir_, ec);
  if (ec) {
    std::fprintf(stderr, "crash_loop: cannot create %s: %s\n", marked_dir_.c_str(),
                 ec.message().c_str());
    return false;
  }
  admin_ =
      options_.database.empty() ? server_.Init() : server_.Init({"--database", options_.database});
  if (admin_.rfind("pmk_", 0) != 0) {
    std::fprintf(stderr, "crash_loop: pointmark-server init gave no admin token\n");
    return false;
  }
  const bool up = server_.Start(ServeFlags());
  g_server_pid = server_.pid();
  if (!up) {
    std::fprintf(stderr, "crash_loop: the server did not start:\n%s\n", server_.Log().c_str());
    return false;
  }
  auto tokens = pb::TokenService::NewStub(server_.channel());
  for (std::string* secret : {&pipeline_, &legal_}) {
    pb::CreateTokenRequest req;
    req.set_role(secret == &pipeline_ ? "pipeline" : "legal");
    req.set_name("crash-loop");
    pb::CreateTokenResponse resp;
    grpc::Status s = tokens->CreateToken(Context(admin_).get(), req, &resp);
    if (!s.ok()) {
      std::fprintf(stderr, "crash_loop: CreateToken: %s\n", s.error_message().c_str());
      return false;
    }
    *secret = resp.secret();
    ledger_.tokens.push_back({resp.token().token_id(), resp.secret(), false});
  }
  // The grace period the server applies, from its own answer.
  auto maintenance = pb::MaintenanceService::NewStub(server_.channel());
  pb::CollectGarbageResponse gc;
  grpc::Status s = maintenance->CollectGarbage(Context(admin_).get(), {}, &gc);
  if (!s.ok() || gc.grace_seconds() == 0) {
    std::fprintf(stderr, "crash_loop: CollectGarbage: %s\n", s.error_message().c_str());
    return false;
  }
  grace_seconds_ = static_cast<int64_t>(gc.grace_seconds());
  CheckAuditChain(0);
  return !Violated();
}

Op Campaign::PickOp(std::mt19937_64& rng) {
  std::discrete_distribution<int> pick(std::begin(kOpWeights), std::end(kOpWeights));
  return static_cast<Op>(pick(rng));
}

OpRecord Campaign::Embed(pb::WatermarkService::Stub& stub, std::mt19937_64& rng, int kill,
                         int index, int n) {
  OpRecord rec = StartRecord(Op::kEmbed);
  rec.stage = "upload";
  // A third of the time, retry an Embed whose outcome is unknown.
  std::string external_id;
  PendingEmbed attempt;
  bool retry = false;
  {
    std::lock_guard lock(ledger_.mu);
    if (!ledger_.pending.empty() && rng() % 3 == 0) {
      auto it =
          std::next(ledger_.pending.begin(), static_cast<long>(rng() % ledger_.pending.size()));
      external_id = it->first;
      attempt = it->second;
      ledger_.pending.erase(it);  // one client retries it at a time
      retry = true;
    }
  }
  if (!retry) {
    external_id =
        "crash-" + std::to_string(kill) + "-" + std::to_string(index) + "-" + std::to_string(n);
    attempt.seed = static_cast<uint32_t>(rng());
    attempt.points = 2500 + static_cast<int>(rng() % 1001);
  }
  const std::string bytes = CloudBytes(attempt.seed, attempt.points);
  pb::EmbedHeader header;
  header.set_name("crash-loop.ply");
  header.set_external_id(external_id);
  header.set_size_bytes(bytes.size());
  header.mutable_params()->set_bits(16);
  header.mutable_params()->set_chip_rate(3);
  header.mutable_params()->set_freq_usage(10);

  auto ctx = Context(pipeline_, kDeadlineSeconds);
  auto stream = stub.Embed(ctx.get());
  WriteUpload<pb::EmbedRequest>(stream.get(), header, bytes);
  pb::EmbedResponse response;
  pb::EmbedResult result;
  std::string marked;
  while (stream->Read(&response)) {
    if (response.has_progress()) {
      if (response.progress().stage() == "store" && rec.stage != "store") {
        Arrive(Aim::kEmbedStore, &rec);
      }
      rec.stage = response.progress().stage();
    } else if (response.has_result()) {
      result = response.result();
      rec.stage = "download";
      rec.aim_done = Clock::now();
    } else if (response.has_chunk()) {
      marked += response.chunk().data();
    }
  }
  rec.status = stream->Finish();
  rec.end = Clock::now();

  std::lock_guard lock(ledger_.mu);
  const std::string& id = result.asset_id();
  if (!id.empty()) ledger_.committed.insert(id);
  // A retry after a result was seen must return that asset, as reused.
  if (retry && !id.empty() && !attempt.asset_id.empty()) {
    Expect(Invariant::kEmbeds, result.reused() && id == attempt.asset_id, kill,
           "retry of " + external_id + " returned " + id + (result.reused() ? "" : " (new)") +
               ", its earlier attempt's result named " + attempt.asset_id);
  }
  if (retry && rec.status.ok()) {
    (result.reused() ? ledger_.retries_reused : ledger_.retries_created)++;
  }
  if (!rec.status.ok()) {
    if (attempt.asset_id.empty()) attempt.asset_id = id;
    ledger_.pending[external_id] = attempt;
    return rec;
  }
  const bool intact = marked.size() == result.marked_size_bytes() &&
                      storage::Sha256Hex(marked) == result.marked_sha256();
  Expect(Invariant::kEmbeds, intact, kill,
         "embed " + id + ": marked copy does not match its result");
  if (!intact || ledger_.embed_ids.count(id)) return rec;
  AckedEmbed acked;
  acked.asset_id = id;
  acked.marked_sha256 = result.marked_sha256();
  acked.marked_path = marked_dir_ + "/" + id + ".ply";
  std::ofstream out(acked.marked_path, std::ios::binary | std::ios::trunc);
  out << marked;
  out.close();
  if (!out) {
    Expect(Invariant::kEmbeds, false, kill, "cannot write " + acked.marked_path);
    return rec;
  }
  ledger_.embed_ids.insert(id);
  ledger_.embeds.push_back(std::move(acked));
  return rec;
}

OpRecord Campaign::Verify(pb::WatermarkService::Stub& stub, std::mt19937_64& rng, int kill) {
  OpRecord rec = StartRecord(Op::kVerify);
  AckedEmbed embed;
  {
    std::lock_guard lock(ledger_.mu);
    embed = ledger_.embeds[rng() % ledger_.embeds.size()];
  }
  VerifyOutcome v = VerifyMarked(stub, legal_, embed);
  rec.status = v.status;
  rec.end = Clock::now();
  if (v.status.ok()) {
    Expect(Invariant::kEmbeds, v.report.decision() == "present", kill,
           "during the load, verify of " + embed.asset_id + " said " + v.report.decision());
  }
  return rec;
}

OpRecord Campaign::CreateToken(pb::TokenService::Stub& stub, int kill, int index, int n) {
  OpRecord rec = StartRecord(Op::kToken);
  pb::CreateTokenRequest req;
  req.set_role(n % 2 == 0 ? "pipeline" : "legal");
  req.set_name("crash-" + std::to_string(kill) + "-" + std::to_string(index) + "-" +
               std::to_string(n));
  pb::CreateTokenResponse resp;
  Arrive(Aim::kToken, &rec);
  rec.status = stub.CreateToken(Context(admin_, kDeadlineSeconds).get(), req, &resp);
  rec.end = rec.aim_done = Clock::now();
  if (rec.status.ok()) {
    std::lock_guard lock(ledger_.mu);
    ledger_.tokens.push_back({resp.token().token_id(), resp.secret(), false});
  }
  return rec;
}

OpRecord Campaign::RotateKey(pb::KeyService::Stub& stub) {
  OpRecord rec = StartRecord(Op::kRotate);
  pb::RotateKeyRequest req;
  req.set_name("default");
  pb::KeyVersion resp;
  Arrive(Aim::kRotate, &rec);
  rec.status = stub.RotateKey(Context(admin_, kDeadlineSeconds).get(), req, &resp);
  rec.end = rec.aim_done = Clock::now();
  if (rec.status.ok()) {
    std::lock_guard lock(ledger_.mu);
    ledger_.key_version = std::max(ledger_.key_version, resp.version());
  }
  return rec;
}

OpRecord Campaign::CollectGarbage(pb::MaintenanceService::Stub& stub) {
  OpRecord rec = StartRecord(Op::kGc);
  pb::CollectGarbageResponse resp;
  Arrive(Aim::kGc, &rec);
  rec.status = stub.CollectGarbage(Context(admin_, kDeadlineSeconds).get(), {}, &resp);
  rec.end = rec.aim_done = Clock::now();
  if (rec.status.ok()) {
    std::lock_guard lock(tally_mu_);
    gc_removed_blobs_ += static_cast<long>(resp.removed_blobs());
    gc_removed_temps_ += static_cast<long>(resp.removed_temp_files());
  }
  return rec;
}

OpRecord Campaign::VerifyAudit(pb::ClaimService::Stub& stub, int kill) {
  OpRecord rec = StartRecord(Op::kAudit);
  AuditAnchor anchor;
  {
    std::lock_guard lock(ledger_.mu);
    anchor = ledger_.head;
  }
  pb::VerifyAuditLogRequest req;
  req.set_anchor(anchor.Text());
  pb::VerifyAuditLogResponse resp;
  rec.status = stub.VerifyAuditLog(Context(admin_, kDeadlineSeconds).get(), req, &resp);
  rec.end = Clock::now();
  if (!rec.status.ok()) return rec;
  Expect(Invariant::kAudit, resp.ok() && resp.head().seq() >= anchor.seq, kill,
         "during the load, audit verify against " + anchor.Text() + ": " + resp.problem() +
             " (head " + std::to_string(resp.head().seq()) + ")");
  std::lock_guard lock(ledger_.mu);
  if (resp.ok() && resp.head().seq() > ledger_.head.seq) {
    ledger_.head = {resp.head().seq(), resp.head().hash()};
  }
  return rec;
}

// A client reached the span `aim` targets; wakes the main thread if it waits for it.
void Campaign::Arrive(Aim aim, OpRecord* rec) {
  rec->aim_point = Clock::now();
  std::lock_guard lock(aim_mu_);
  if (armed_ != aim) return;
  armed_ = Aim::kAnywhere;
  aim_arrived_ = true;
  aim_cv_.notify_one();
}

Aim Campaign::PickAim() {
  if (rng_() % 2 == 0) return Aim::kAnywhere;
  return static_cast<Aim>(1 + rng_() % (kAims - 1));
}

// Waits (at most 10 s) for a client to reach the aimed span, then a random
// fraction of 1.5 times that span's mean duration so far.
void Campaign::WaitForAim(Aim aim) {
  const int a = static_cast<int>(aim);
  {
    std::unique_lock lock(aim_mu_);
    armed_ = aim;
    aim_arrived_ = false;
    aim_cv_.wait_for(lock, std::chrono::seconds(10), [&] { return aim_arrived_; });
    armed_ = Aim::kAnywhere;
  }
  const double mean_ms = span_n_[a] > 0 ? span_sum_ms_[a] / span_n_[a] : 5.0;
  std::uniform_real_distribution<double> into(0, 1.5 * mean_ms);
  std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(into(rng_)));
}

void Campaign::RunClient(int kill, int index, std::shared_ptr<grpc::Channel> channel,
                         std::atomic<bool>* stop, std::vector<OpRecord>* records) {
  std::mt19937_64 rng(options_.seed * 1000003 + static_cast<uint64_t>(kill) * 101 +
                      static_cast<uint64_t>(index));
  auto watermark = pb::WatermarkService::NewStub(channel);
  auto tokens = pb::TokenService::NewStub(channel);
  auto keys = pb::KeyService::NewStub(channel);
  auto maintenance = pb::MaintenanceService::NewStub(channel);
  auto claims = pb::ClaimService::NewStub(channel);
  for (int n = 0; !stop->load(); ++n) {
    Op op = PickOp(rng);
    if (op == Op::kVerify) {
      std::lock_guard lock(ledger_.mu);
      if (ledger_.embeds.empty()) op = Op::kEmbed;
    }
    switch (op) {
      case Op::kEmbed:
        records->push_back(Embed(*watermark, rng, kill, index, n));
        break;
      case Op::kVerify:
        records->push_back(Verify(*watermark, rng, kill));
        break;
      case Op::kToken:
        records->push_back(CreateToken(*tokens, kill, index, n));
        break;
      case Op::kRotate:
        records->push_back(RotateKey(*keys));
        break;
      case Op::kGc:
        records->push_back(CollectGarbage(*maintenance));
        break;
      case Op::kAudit:
        records->push_back(VerifyAudit(*claims, kill));
        break;
    }
  }
}

// The aimed span of a call: the Aim it belongs to, or kAnywhere for none.
Aim AimOf(const OpRecord& r) {
  switch (r.op) {
    case Op::kToken:
      return Aim::kToken;
    case Op::kRotate:
      return Aim::kRotate;
    case Op::kGc:
      return Aim::kGc;
    case Op::kEmbed:
      return Aim::kEmbedStore;
    default:
      return Aim::kAnywhere;
  }
}

void Campaign::TallyKill(int kill, Aim aim, Clock::time_point kill_time,
                         const std::vector<OpRecord>& records, int into_ms) {
  bool in_flight[kOps] = {};
  bool hit = false;
  std::map<std::string, int> stages;
  std::string line;
  for (const OpRecord& r : records) {
    if (r.start >= kill_time) continue;  // began after the kill: never reached a server
    const int k = static_cast<int>(r.op);
    ++started_[k];
    if (r.status.ok()) ++ok_[k];
    const Aim span = AimOf(r);
    if (r.end < kill_time && r.status.ok() && span != Aim::kAnywhere &&
        r.aim_point != Clock::time_point() && r.aim_done > r.aim_point) {
      span_sum_ms_[static_cast<int>(span)] +=
          std::chrono::duration<double, std::milli>(r.aim_done - r.aim_point).count();
      ++span_n_[static_cast<int>(span)];
    }
    if (r.end < kill_time) {
      // Nothing but the kill may fail a call.
      Expect(Invariant::kCalls, r.status.ok(), kill,
             std::string(OpName(r.op)) + " failed before the kill: " +
                 std::to_string(r.status.error_code()) + " " + r.status.error_message());
      continue;
    }
    in_flight[k] = true;
    if (!r.status.ok()) ++cut_[k];
    if (r.op == Op::kEmbed) {
      ++stages[r.stage];
      ++embed_stage_at_kill_[r.stage];
    }
    if (aim != Aim::kAnywhere && span == aim) {
      hit = hit || aim != Aim::kEmbedStore || r.stage == "store";
    }
  }
  ++aimed_[static_cast<int>(aim)];
  if (hit) ++aim_hits_[static_cast<int>(aim)];
  bool any = false;
  for (int k = 0; k < kOps; ++k) {
    if (!in_flight[k]) continue;
    any = true;
    ++kills_with_[k];
    line += std::string(line.empty() ? "" : ", ") + OpName(static_cast<Op>(k));
  }
  if (!any) ++kills_idle_;
  std::string embed_stages;
  for (const auto& [stage, count] : stages) {
    embed_stages += (embed_stages.empty() ? "" : " ") + stage + "x" + std::to_string(count);
  }
  std::printf("kill %3d/%d aimed %s, %4d ms into the load: in flight: %s%s%s\n", kill,
              options_.kills, AimName(aim), into_ms, any ? line.c_str() : "nothing",
              embed_stages.empty() ? "" : "; embed steps: ", embed_stages.c_str());
  std::fflush(stdout);
}

void Campaign::RunRound(int kill) {
  std::atomic<bool> stop{false};
  std::vector<std::vector<OpRecord>> records(options_.clients);
  std::vector<std::thread> clients;
  const std::shared_ptr<grpc::Channel> channel = server_.channel();
  const Clock::time_point load_start = Clock::now();
  for (int i = 0; i < options_.clients; ++i) {
    clients.emplace_back(&Campaign::RunClient, this, kill, i, channel, &stop, &records[i]);
  }
  const Aim aim = PickAim();
  std::uniform_int_distribution<int> delay(options_.min_delay_ms, options_.max_delay_ms);
  std::this_thread::sleep_for(std::chrono::milliseconds(delay(rng_)));
  if (aim != Aim::kAnywhere) WaitForAim(aim);
  stop = true;
  const Clock::time_point kill_time = Clock::now();
  server_.Signal(SIGKILL);
  server_.Wait();
  for (std::thread& t : clients) t.join();
  const int into_ms = static_cast<int>(
      std::chrono::duration_cast<std::chrono::milliseconds>(kill_time - load_start).count());
  delay_total_ms_ += into_ms;
  std::vector<OpRecord> all;
  for (auto& r : records) all.insert(all.end(), r.begin(), r.end());
  TallyKill(kill, aim, kill_time, all, into_ms);
}

// ------------------------------------------------------- checks, server down

void Campaign::CheckWhileDown(int kill, bool all) {
  ReadOnlyDb db(data_dir_, options_.database);
  CheckDatabase(kill, db);
  CheckBlobs(kill, db, all);
  CheckCommittedRows(kill, db);
}

void Campaign::CheckDatabase(int kill, ReadOnlyDb& db) {
  std::vector<std::vector<std::string>> rows;
  if (db.postgres()) {
    // PostgreSQL checks its own pages and enforces foreign keys on every
    // commit; what is left to see is that the rows are readable.
    const bool ok = db.Query("SELECT COUNT(*) FROM audit_log", &rows);
    Expect(Invariant::kIntegrity, ok && rows.size() == 1, kill,
           "PostgreSQL rows unreadable: " + db.error());
    return;
  }
  bool ok = db.Query("PRAGMA integrity_check", &rows);
  Expect(Invariant::kIntegrity, ok && rows.size() == 1 && rows[0][0] == "ok", kill,
         "integrity_check: " + (ok ? (rows.empty() ? "no rows" : rows[0][0]) : db.error()));
  ok = db.Query("PRAGMA foreign_key_check", &rows);
  Expect(Invariant::kIntegrity, ok && rows.empty(), kill,
         "foreign_key_check: " + (ok ? std::to_string(rows.size()) + " rows" : db.error()));
}

// Presence of every referenced blob; its hash when first seen, for a sample of
// the others, or for all of them (`all`).
void Campaign::CheckBlobs(int kill, ReadOnlyDb& db, bool all) {
  std::vector<std::vector<std::string>> rows;
  if (!db.Query(kReferencedBlobsSql, &rows)) {
    Expect(Invariant::kBlobs, false, kill, "cannot list referenced blobs: " + db.error());
    return;
  }
  std::vector<std::string> old;
  std::vector<std::string> to_hash;
  for (const auto& row : rows) {
    const std::string& hash = row[0];
    std::error_code ec;
    const bool present = fs::is_regular_file(BlobPath(blobs_dir_, hash), ec);
    Expect(Invariant::kBlobs, present, kill, "referenced blob " + hash + " is missing");
    if (!present) continue;
    (all || !hashed_.count(hash) ? to_hash : old).push_back(hash);
  }
  std::shuffle(old.begin(), old.end(), rng_);
  old.resize(std::min(old.size(), static_cast<size_t>(options_.sample) * 8));
  to_hash.insert(to_hash.end(), old.begin(), old.end());
  for (const std::string& hash : to_hash) {
    const std::string actual = HashOfFile(BlobPath(blobs_dir_, hash));
    Expect(Invariant::kBlobs, actual == hash, kill,
           "blob " + hash + " holds bytes hashing to " + actual);
    hashed_.insert(hash);
    ++blobs_hashed_;
  }
}

// Every asset id a client saw is a row, and an acknowledged one names the
// marked copy the client received.
void Campaign::CheckCommittedRows(int kill, ReadOnlyDb& db) {
  std::vector<std::vector<std::string>> rows;
  if (!db.Query("SELECT id, marked_blob FROM assets", &rows)) {
    Expect(Invariant::kEmbeds, false, kill, "cannot list assets: " + db.error());
    return;
  }
  std::map<std::string, std::string> marked_blob;
  for (const auto& row : rows) marked_blob[row[0]] = row[1];
  std::lock_guard lock(ledger_.mu);
  for (const std::string& id : ledger_.committed) {
    Expect(Invariant::kEmbeds, marked_blob.count(id) == 1, kill,
           "asset " + id + ", returned to a client, has no row");
  }
  for (const AckedEmbed& e : ledger_.embeds) {
    auto it = marked_blob.find(e.asset_id);
    Expect(Invariant::kEmbeds, it != marked_blob.end() && it->second == e.marked_sha256, kill,
           "asset " + e.asset_id + " does not name the marked copy its client received");
  }
}

// Ages every blob and temp file past the grace period, as if the server had
// been down that long: what a killed call left is then an old orphan that GC
// must remove, and old referenced blobs must survive it.
void Campaign::AgeBlobFiles(ReadOnlyDb& db) {
  std::vector<std::vector<std::string>> rows;
  std::set<std::string> referenced;
  if (db.Query(kReferencedBlobsSql, &rows)) {
    for (const auto& row : rows) referenced.insert(row[0]);
  }
  const DiskBlobs disk = ListDiskBlobs(blobs_dir_);
  const fs::file_time_type past = fs::file_time_type::clock::now() -
                                  std::chrono::seconds(grace_seconds_) - std::chrono::hours(1);
  const fs::file_time_type young = past + std::chrono::hours(1);  // not aged before
  std::error_code ec;
  for (const auto& [hash, mtime] : disk.blobs) {
    fs::last_write_time(BlobPath(blobs_dir_, hash), past, ec);
    if (!referenced.count(hash) && mtime > young) ++orphans_aged_;
  }
  for (const auto& [path, mtime] : disk.temps) {
    fs::last_write_time(path, past, ec);
    if (mtime > young) ++temps_aged_;
  }
}

// ---------------------------------------------------- checks, server running

bool Campaign::Restart(int kill) {
  const Clock::time_point begin = Clock::now();
  const bool up = server_.Start(ServeFlags());
  g_server_pid = server_.pid();
  Expect(Invariant::kRestart, up, kill, "the server did not come back:\n" + server_.Log());
  restart_ms_sum_ += std::chrono::duration<double, std::milli>(Clock::now() - begin).count();
  ++restarts_;
  return up;
}

// Starts the server and SIGKILLs it a random fraction of a usual restart into
// its start (opening the escrow, SQLite's WAL recovery, binding): the restart
// after it must still find the escrow whole.
void Campaign::KillDuringStartup() {
  const std::string log = data_dir_ + "/startup-kill.log";  // beside ServerProcess's logs
  std::vector<std::string> args = {
      POINTMARK_SERVER_BIN,    "serve", "--data-dir", data_dir_, "--listen", "127.0.0.1:0",
      "--gc-interval-seconds", "0"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return;
  g_server_pid = pid;
  const double mean_ms = restarts_ > 0 ? restart_ms_sum_ / restarts_ : 100.0;
  std::uniform_real_distribution<double> into(0, mean_ms);
  std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(into(rng_)));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ++startup_kills_;
  if (testing::ReadWholeFile(log).find("listening on") == std::string::npos) {
    ++startup_kills_before_listening_;
  }
}

void Campaign::CheckAfterRestart(int kill, bool all, bool gc) {
  CheckAuditChain(kill);
  CheckAssetsListed(kill);
  CheckEmbedsVerify(kill, all);
  CheckTokensAndKeys(kill, all);
  if (gc) CheckGarbageCollected(kill);
}

// Against the highest head any acknowledged call returned: the log must still
// hold it unchanged.
void Campaign::CheckAuditChain(int kill) {
  auto claims = pb::ClaimService::NewStub(server_.channel());
  AuditAnchor anchor;
  {
    std::lock_guard lock(ledger_.mu);
    anchor = ledger_.head;
  }
  pb::VerifyAuditLogRequest req;
  req.set_anchor(anchor.Text());
  pb::VerifyAuditLogResponse resp;
  grpc::Status s = claims->VerifyAuditLog(Context(admin_).get(), req, &resp);
  Expect(Invariant::kAudit, s.ok() && resp.ok() && resp.head().seq() >= anchor.seq, kill,
         "audit verify against " + anchor.Text() + ": " + s.error_message() + resp.problem() +
             " (first bad seq " + std::to_string(resp.first_bad_seq()) + ", head " +
             std::to_string(resp.head().seq()) + ")");
  if (s.ok() && resp.ok()) {
    std::lock_guard lock(ledger_.mu);
    ledger_.head = {resp.head().seq(), resp.head().hash()};
  }
}

void Campaign::CheckAssetsListed(int kill) {
  auto assets = pb::AssetService::NewStub(server_.channel());
  std::map<std::string, std::string> listed;  // id -> marked_sha256
  pb::ListAssetsRequest req;
  req.set_page_size(500);
  do {
    pb::ListAssetsResponse resp;
    grpc::Status s = assets->ListAssets(Context(admin_).get(), req, &resp);
    if (!s.ok()) {
      Expect(Invariant::kEmbeds, false, kill, "ListAssets: " + s.error_message());
      return;
    }
    for (const pb::Asset& a : resp.assets()) listed[a.asset_id()] = a.marked_sha256();
    req.set_page_token(resp.next_page_token());
  } while (!req.page_token().empty());
  std::lock_guard lock(ledger_.mu);
  for (const std::string& id : ledger_.committed) {
    Expect(Invariant::kEmbeds, listed.count(id) == 1, kill, "asset " + id + " is not listed");
  }
  for (const AckedEmbed& e : ledger_.embeds) {
    auto it = listed.find(e.asset_id);
    Expect(Invariant::kEmbeds, it != listed.end() && it->second == e.marked_sha256, kill,
           "asset " + e.asset_id + " is listed with another marked copy");
  }
}

// The embeds not verified since their acknowledgement, plus a sample of the
// others (or all of them).
void Campaign::CheckEmbedsVerify(int kill, bool all) {
  std::vector<AckedEmbed> embeds;
  std::vector<size_t> chosen;
  {
    std::lock_guard lock(ledger_.mu);
    embeds = ledger_.embeds;
  }
  for (size_t i = 0; i < embeds.size(); ++i) {
    if (all || !embeds[i].checked) chosen.push_back(i);
  }
  for (size_t i : Sample(embeds.size(), chosen)) chosen.push_back(i);
  auto watermark = pb::WatermarkService::NewStub(server_.channel());
  for (size_t i : chosen) {
    VerifyOutcome v = VerifyMarked(*watermark, legal_, embeds[i]);
    Expect(Invariant::kEmbeds, v.status.ok() && v.report.decision() == "present", kill,
           "acknowledged embed " + embeds[i].asset_id +
               " does not verify: " + v.status.error_message() + v.report.decision());
    ++embeds_verified_;
  }
  std::lock_guard lock(ledger_.mu);
  for (size_t i : chosen) ledger_.embeds[i].checked = true;
}

void Campaign::CheckTokensAndKeys(int kill, bool all) {
  std::vector<AckedToken> tokens;
  uint32_t key_version;
  {
    std::lock_guard lock(ledger_.mu);
    tokens = ledger_.tokens;
    key_version = ledger_.key_version;
  }
  std::vector<size_t> chosen;
  for (size_t i = 0; i < tokens.size(); ++i) {
    if (all || !tokens[i].checked) chosen.push_back(i);
  }
  for (size_t i : Sample(tokens.size(), chosen)) chosen.push_back(i);
  // Any role may list assets: the cheapest call that authenticates.
  auto assets = pb::AssetService::NewStub(server_.channel());
  for (size_t i : chosen) {
    pb::ListAssetsRequest req;
    req.set_page_size(1);
    pb::ListAssetsResponse resp;
    grpc::Status s = assets->ListAssets(Context(tokens[i].secret).get(), req, &resp);
    Expect(Invariant::kAcks, s.ok(), kill,
           "acknowledged token " + tokens[i].id + " is refused: " + s.error_message());
  }
  {
    std::lock_guard lock(ledger_.mu);
    for (size_t i : chosen) ledger_.tokens[i].checked = true;
  }
  auto keys = pb::KeyService::NewStub(server_.channel());
  pb::ListKeysRequest req;
  req.set_name("default");
  pb::ListKeysResponse resp;
  grpc::Status s = keys->ListKeys(Context(admin_).get(), req, &resp);
  bool listed = key_version == 0;
  for (const pb::KeyVersion& v : resp.versions()) listed = listed || v.version() == key_version;
  Expect(Invariant::kAcks, s.ok() && listed, kill,
         "acknowledged key version default:" + std::to_string(key_version) + " is not listed " +
             s.error_message());
}

// A gc on the idle server, then no unreferenced blob or temp file older than
// the grace period may be left, and every referenced blob still is.
void Campaign::CheckGarbageCollected(int kill) {
  auto maintenance = pb::MaintenanceService::NewStub(server_.channel());
  const fs::file_time_type before = fs::file_time_type::clock::now();
  pb::CollectGarbageResponse resp;
  grpc::Status s = maintenance->CollectGarbage(Context(admin_).get(), {}, &resp);
  Expect(Invariant::kGc, s.ok(), kill, "CollectGarbage: " + s.error_message());
  if (!s.ok()) return;
  ++gc_checks_;
  gc_removed_blobs_ += static_cast<long>(resp.removed_blobs());
  gc_removed_temps_ += static_cast<long>(resp.removed_temp_files());
  grace_seconds_ = static_cast<int64_t>(resp.grace_seconds());
  const fs::file_time_type old = before - std::chrono::seconds(grace_seconds_);
  if (plant_orphan_) PlantOldOrphan();

  ReadOnlyDb db(data_dir_, options_.database);  // beside the running server: WAL readers
  std::vector<std::vector<std::string>> rows;
  if (!db.Query(kReferencedBlobsSql, &rows)) {
    Expect(Invariant::kGc, false, kill, "cannot list referenced blobs: " + db.error());
    return;
  }
  std::set<std::string> referenced;
  for (const auto& row : rows) referenced.insert(row[0]);
  const DiskBlobs disk = ListDiskBlobs(blobs_dir_);
  for (const auto& [hash, mtime] : disk.blobs) {
    Expect(Invariant::kGc, referenced.count(hash) || mtime >= old, kill,
           "orphan blob " + hash + " older than the grace period survived gc");
  }
  for (const auto& [path, mtime] : disk.temps) {
    Expect(Invariant::kGc, mtime >= old, kill,
           "temp file " + path + " older than the grace period survived gc");
  }
  for (const std::string& hash : referenced) {
    Expect(Invariant::kBlobs, disk.blobs.count(hash) == 1, kill,
           "gc removed the referenced blob " + hash);
  }
}

// ---------------------------------------------------------------- sabotage

// The first kill after which there is an acknowledged embed and a token the
// load created (not the clients' own).
bool Campaign::CanSabotage() {
  std::lock_guard lock(ledger_.mu);
  return !ledger_.embeds.empty() && ledger_.tokens.size() > 2;
}

// Breaks the escrow while the server is down, as the named invariant
// describes; the checks that follow must report it.
void Campaign::Sabotage() {
  sabotaged_ = true;
  std::string sql;
  std::lock_guard lock(ledger_.mu);
  const std::string& what = options_.sabotage;
  if (what == "blob") {  // one bit of an acknowledged marked copy
    const std::string path = BlobPath(blobs_dir_, ledger_.embeds.back().marked_sha256);
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    char c = 0;
    f.read(&c, 1);
    c ^= 1;
    f.seekp(0);
    f.write(&c, 1);
  } else if (what == "row") {
    sql = "DELETE FROM assets WHERE id = '" + ledger_.embeds.back().asset_id + "'";
  } else if (what == "audit") {
    sql = "DELETE FROM audit_log WHERE seq = (SELECT MAX(seq) FROM audit_log)";
  } else if (what == "token") {
    sql = "DELETE FROM tokens WHERE id = '" + ledger_.tokens.back().id + "'";
  } else if (what == "gc") {
    plant_orphan_ = true;
  }
  if (sql.empty()) return;
  if (!options_.database.empty()) {
    // PostgreSQL enforces the foreign keys a raw SQLite connection does not:
    // the rows that name the asset go first.
    if (what == "row") {
      const std::string id = ledger_.embeds.back().asset_id;
      sql = "DELETE FROM asset_patch_cache WHERE asset_id = '" + id +
            "'; DELETE FROM asset_derived WHERE asset_id = '" + id +
            "'; DELETE FROM asset_cache_use WHERE asset_id = '" + id +
            "'; DELETE FROM claims WHERE asset_id = '" + id + "'; " + sql;
    }
    Result<storage::Database> pg = storage::Database::OpenPostgres(options_.database);
    const Status done = pg.ok() ? pg->Exec(sql) : pg.status();
    if (!done.ok())
      std::fprintf(stderr, "crash_loop: sabotage failed: %s\n", done.ToString().c_str());
    return;
  }
  sqlite3* db = nullptr;
  if (sqlite3_open_v2((data_dir_ + "/escrow.db").c_str(), &db, SQLITE_OPEN_READWRITE, nullptr) ==
      SQLITE_OK) {
    sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr);
  }
  sqlite3_close_v2(db);
}

// An unreferenced blob older than the grace period, right after gc: what a gc
// that skipped one would leave.
void Campaign::PlantOldOrphan() {
  plant_orphan_ = false;
  const std::string bytes = "crash loop orphan";
  const std::string hash = storage::Sha256Hex(bytes);
  std::error_code ec;
  fs::create_directories(blobs_dir_ + "/" + hash.substr(0, 2), ec);
  std::ofstream(BlobPath(blobs_dir_, hash), std::ios::binary) << bytes;
  fs::last_write_time(BlobPath(blobs_dir_, hash),
                      fs::file_time_type::clock::now() - std::chrono::seconds(grace_seconds_) -
                          std::chrono::hours(1),
                      ec);
}

// ------------------------------------------------------------------ summary

void Campaign::PrintSummary(double wall_seconds) const {
  std::printf(
      "\ncrash loop: %d of %d kills, seed %llu, %d clients; each kill %d-%d ms into the "
      "load, aimed ones then wait for their call (mean %.0f ms); wall time %.1f s\n",
      kills_done_, options_.kills, static_cast<unsigned long long>(options_.seed), options_.clients,
      options_.min_delay_ms, options_.max_delay_ms,
      kills_done_ > 0 ? static_cast<double>(delay_total_ms_) / kills_done_ : 0.0, wall_seconds);
  std::printf("\n| operation | started | ok | cut by the kill | kills with one in flight |\n");
  std::printf("| --- | ---: | ---: | ---: | ---: |\n");
  for (int k = 0; k < kOps; ++k) {
    std::printf("| %s | %ld | %ld | %ld | %ld |\n", OpName(static_cast<Op>(k)), started_[k], ok_[k],
                cut_[k], kills_with_[k]);
  }
  std::printf("| (nothing) | | | | %ld |\n", kills_idle_);
  std::string stages;
  for (const auto& [stage, count] : embed_stage_at_kill_) {
    stages += (stages.empty() ? "" : ", ") + stage + " " + std::to_string(count);
  }
  std::printf("\nembeds in flight at a kill, by last step seen: %s\n",
              stages.empty() ? "none" : stages.c_str());
  std::printf(
      "extra kills during a restart: %ld (%ld before it was listening; mean restart %.0f ms)\n",
      startup_kills_, startup_kills_before_listening_,
      restarts_ > 0 ? restart_ms_sum_ / restarts_ : 0.0);
  std::printf("embed retries of an unknown outcome: %d reused the committed asset, %d created it\n",
              ledger_.retries_reused, ledger_.retries_created);
  std::printf("\n| invariant | checks | violations |\n| --- | ---: | ---: |\n");
  for (int i = 0; i < kInvariants; ++i) {
    std::printf("| %s | %ld | %ld |\n", InvariantName(static_cast<Invariant>(i)),
                invariants_[i].checks, invariants_[i].violations);
  }
  std::printf(
      "\nacknowledged: %zu embeds (%zu asset ids seen), %zu tokens, key default up to v%u, "
      "audit head seq %llu\n",
      ledger_.embeds.size(), ledger_.committed.size(), ledger_.tokens.size(), ledger_.key_version,
      static_cast<unsigned long long>(ledger_.head.seq));
  std::printf(
      "each round verified the embeds acknowledged since the last one plus %d older ones, hashed "
      "new blobs plus %d older ones; the final round verified and hashed all (%ld verifies, %ld "
      "hashes)\n",
      options_.sample, options_.sample * 8, embeds_verified_, blobs_hashed_);
  std::printf(
      "aged past the grace period (%lld s): %ld orphan blobs, %ld temp files; "
      "gc removed %ld blobs, %ld temp files (%ld checked runs on the idle server, the "
      "rest by gc calls in the load)\n",
      static_cast<long long>(grace_seconds_), orphans_aged_, temps_aged_, gc_removed_blobs_,
      gc_removed_temps_, gc_checks_);
  std::printf(
      "\n| kill aimed at | kills | aimed call in flight | mean span (ms) |\n"
      "| --- | ---: | ---: | ---: |\n");
  for (int a = 0; a < kAims; ++a) {
    std::printf("| %s | %ld | %s | %s |\n", AimName(static_cast<Aim>(a)), aimed_[a],
                a == 0 ? "" : std::to_string(aim_hits_[a]).c_str(),
                a == 0 || span_n_[a] == 0
                    ? ""
                    : std::to_string(static_cast<int>(span_sum_ms_[a] / span_n_[a] + 0.5)).c_str());
  }
  for (const std::string& v : violations_) std::printf("VIOLATION %s\n", v.c_str());
  std::fflush(stdout);
}

int Campaign::Run() {
  const Clock::time_point begin = Clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - begin).count(); };
  if (!Setup()) {
    PrintSummary(seconds());
    return 1;
  }
  for (int kill = 1; kill <= options_.kills && !Violated(); ++kill) {
    const bool last = kill == options_.kills;
    RunRound(kill);
    kills_done_ = kill;
    if (Violated()) break;
    const bool sabotage = !sabotaged_ && !options_.sabotage.empty() && CanSabotage();
    if (sabotage) Sabotage();
    CheckWhileDown(kill, last);
    {
      ReadOnlyDb db(data_dir_, options_.database);
      AgeBlobFiles(db);
    }
    if (rng_() % 8 == 0) KillDuringStartup();
    if (!Restart(kill)) break;
    CheckAfterRestart(kill, last, last || sabotage || rng_() % 2 == 0);
  }
  if (!Violated()) {
    // A graceful stop after the campaign, and the file once more.
    const int code = server_.Stop();
    Expect(Invariant::kRestart, code == 0, options_.kills,
           "SIGTERM stop exited " + std::to_string(code) + ":\n" + server_.Log());
    ReadOnlyDb db(data_dir_, options_.database);
    CheckDatabase(options_.kills, db);
  }
  PrintSummary(seconds());
  if (Violated()) {
    std::printf("crash loop FAILED; data kept in %s\n", options_.work_dir.c_str());
    return 1;
  }
  std::printf("crash loop passed\n");
  return 0;
}

}  // namespace
}  // namespace pointmark::server

int main(int argc, char** argv) {
  signal(SIGTERM, pointmark::server::KillServerAndExit);
  signal(SIGINT, pointmark::server::KillServerAndExit);
  pointmark::server::Options options;
  if (!pointmark::server::ParseOptions(argc, argv, &options)) {
    std::fputs(pointmark::server::kUsage, stderr);
    return 2;
  }
  bool made_work_dir = false;
  if (options.work_dir.empty()) {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "pointmark-crash-loop-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) {
      std::perror("crash_loop: mkdtemp");
      return 1;
    }
    options.work_dir = pattern;
    made_work_dir = true;
  } else {
    std::error_code ec;
    if (std::filesystem::exists(options.work_dir + "/data", ec)) {
      std::fprintf(stderr, "crash_loop: %s/data exists; give a new --work-dir\n",
                   options.work_dir.c_str());
      return 2;
    }
    std::filesystem::create_directories(options.work_dir, ec);
  }
  // PostgreSQL: a server of the campaign's own, alive until it ends.
  std::unique_ptr<pointmark::storage::testing::PostgresServer> postgres;
  if (options.backend == "postgresql") {
    auto started = pointmark::storage::testing::PostgresServer::Start();
    if (!started.ok()) {
      std::fprintf(stderr, "crash_loop: %s\n", started.status().ToString().c_str());
      return 1;
    }
    postgres = std::move(started).value();
    auto url = postgres->CreateDatabase("crash_loop");
    if (!url.ok()) {
      std::fprintf(stderr, "crash_loop: %s\n", url.status().ToString().c_str());
      return 1;
    }
    options.database = *url;
  }
  const bool keep = options.keep;
  const std::string work_dir = options.work_dir;
  int code;
  {
    pointmark::server::Campaign campaign(std::move(options));
    code = campaign.Run();
  }
  if (code == 0 && !keep) {
    std::error_code ec;
    if (made_work_dir) {
      std::filesystem::remove_all(work_dir, ec);
    } else {
      std::filesystem::remove_all(work_dir + "/data", ec);
      std::filesystem::remove_all(work_dir + "/marked", ec);
      std::filesystem::remove(work_dir + "/data.master.key", ec);
    }
  }
  return code;
}
