// The offline commands of pointmark-server (init, admin-token), run in process
// on a real data dir.
#include "server/server_app.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "server_process.h"
#include "server_test_util.h"
#include "storage/escrow.h"

namespace pointmark::server {
namespace {

using testing::TempDir;

ServerConfig ConfigIn(const TempDir& dir) {
  ServerConfig config;
  config.data_dir = dir.path() + "/data";
  config.master_key_file = dir.path() + "/master.key";
  return config;
}

storage::EscrowOptions EscrowIn(const ServerConfig& config) {
  storage::EscrowOptions options;
  options.data_dir = config.data_dir;
  return options;
}

std::vector<std::string> AuditCallers(storage::Escrow& escrow) {
  std::vector<std::string> callers;
  Status s = escrow.WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(storage::Page<storage::AuditEntry> page, tx.audit().List({}));
    for (const auto& e : page.items) callers.push_back(e.caller + " " + e.rpc);
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return callers;
}

// Issue 14, finding 6: escrow.db was created before the key and token
// transaction, so a crash in between left an escrow without an admin that a
// second init refused to touch.
TEST(ServerInitTest, RegressionInitInterruptedAfterTheDatabaseIsResumed) {
  TempDir dir;
  const ServerConfig config = ConfigIn(dir);
  {
    // What init had done when it crashed: the master key, then the database.
    Result<storage::MasterKey> key = storage::MasterKey::CreateFile(config.master_key_file);
    ASSERT_TRUE(key.ok()) << key.status().ToString();
    ASSERT_TRUE(storage::Escrow::Open(EscrowIn(config), *key).ok());
  }
  std::ostringstream out;
  const Status resumed = RunInit(config, out);
  ASSERT_TRUE(resumed.ok()) << resumed.ToString();
  EXPECT_NE(out.str().find("resumed an interrupted init"), std::string::npos) << out.str();
  const std::string token = testing::LastLine(out.str());

  const storage::MasterKey key = *storage::MasterKey::FromFile(config.master_key_file);
  {
    auto escrow = *storage::Escrow::Open(EscrowIn(config), key);
    Result<storage::Principal> admin = escrow->Authenticate(token);
    ASSERT_TRUE(admin.ok()) << admin.status().ToString();
    EXPECT_EQ(admin->role, storage::Role::kAdmin);
    EXPECT_TRUE(escrow->VerifyAuditLog()->ok);
  }
  // Initialised now: a third init refuses and names the break-glass command.
  std::ostringstream again;
  const Status refused = RunInit(config, again);
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.message().find("admin-token"), std::string::npos) << refused.ToString();
}

TEST(ServerInitTest, AdminTokenIsBreakGlassOfflineAndAudited) {
  TempDir dir;
  const ServerConfig config = ConfigIn(dir);
  std::ostringstream init_out;
  ASSERT_TRUE(RunInit(config, init_out).ok()) << init_out.str();
  const storage::MasterKey key = *storage::MasterKey::FromFile(config.master_key_file);
  {
    // A running server holds the data dir: the command refuses.
    auto running = *storage::Escrow::Open(EscrowIn(config), key);
    std::ostringstream out;
    const Status locked = RunAdminToken(config, "lost it", out);
    EXPECT_EQ(locked.code(), StatusCode::kFailedPrecondition) << locked.ToString();
    EXPECT_NE(locked.message().find("is locked"), std::string::npos) << locked.ToString();
    EXPECT_TRUE(out.str().empty());
  }
  std::ostringstream out;
  const Status made = RunAdminToken(config, "lost it", out);
  ASSERT_TRUE(made.ok()) << made.ToString();
  const std::string token = testing::LastLine(out.str());
  auto escrow = *storage::Escrow::Open(EscrowIn(config), key);
  Result<storage::Principal> admin = escrow->Authenticate(token);
  ASSERT_TRUE(admin.ok()) << admin.status().ToString();
  EXPECT_EQ(admin->role, storage::Role::kAdmin);
  const std::vector<std::string> callers = AuditCallers(*escrow);
  ASSERT_FALSE(callers.empty());
  EXPECT_EQ(callers.back(), "break-glass CreateToken");
  EXPECT_TRUE(escrow->VerifyAuditLog()->ok);
  escrow.reset();

  // Without the master key nothing happens.
  ServerConfig wrong = config;
  wrong.master_key_file = dir.path() + "/absent.key";
  EXPECT_EQ(RunAdminToken(wrong, "x", out).code(), StatusCode::kNotFound);
  ServerConfig empty = config;
  empty.data_dir = dir.path() + "/nothing";
  EXPECT_EQ(RunAdminToken(empty, "x", out).code(), StatusCode::kFailedPrecondition);
}

// Issue 15, item 7: the systemd unit left the first admin token in the
// journal forever. With --token-file it goes to a new 0600 file only.
TEST(ServerInitTest, TokenFileHoldsTheTokenAndStdoutDoesNot) {
  TempDir dir;
  const ServerConfig config = ConfigIn(dir);
  const std::string path = dir.path() + "/initial-admin-token";
  std::ostringstream out;
  ASSERT_TRUE(RunInit(config, out, path).ok()) << out.str();
  std::string token = testing::ReadWholeFile(path);
  ASSERT_FALSE(token.empty());
  ASSERT_EQ(token.back(), '\n');
  token.pop_back();
  EXPECT_EQ(out.str().find(token), std::string::npos) << out.str();
  EXPECT_NE(out.str().find(path), std::string::npos) << out.str();
  EXPECT_EQ(std::filesystem::status(path).permissions(),
            std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
  const storage::MasterKey key = *storage::MasterKey::FromFile(config.master_key_file);
  {
    auto escrow = *storage::Escrow::Open(EscrowIn(config), key);
    Result<storage::Principal> admin = escrow->Authenticate(token);
    ASSERT_TRUE(admin.ok()) << admin.status().ToString();
    EXPECT_EQ(admin->role, storage::Role::kAdmin);
  }
  // The break-glass token the same way; an existing file is never replaced.
  std::ostringstream again;
  const Status exists = RunAdminToken(config, "lost it", again, path);
  EXPECT_EQ(exists.code(), StatusCode::kAlreadyExists) << exists.ToString();
  EXPECT_NE(exists.message().find("--token-file"), std::string::npos) << exists.ToString();
  EXPECT_EQ(testing::ReadWholeFile(path), token + "\n");
  const std::string second = dir.path() + "/break-glass-token";
  ASSERT_TRUE(RunAdminToken(config, "lost it", again, second).ok()) << again.str();
  std::string made = testing::ReadWholeFile(second);
  ASSERT_FALSE(made.empty());
  made.pop_back();
  auto escrow = *storage::Escrow::Open(EscrowIn(config), key);
  EXPECT_TRUE(escrow->Authenticate(made).ok());
}

// A token file that cannot be made stops init before anything is created,
// and a failed command leaves no token file behind.
TEST(ServerInitTest, TokenFileThatCannotBeMadeCreatesNothing) {
  TempDir dir;
  const ServerConfig config = ConfigIn(dir);
  std::ostringstream out;
  const Status refused = RunInit(config, out, dir.path() + "/no/such/dir/token");
  EXPECT_EQ(refused.code(), StatusCode::kNotFound) << refused.ToString();
  EXPECT_FALSE(std::filesystem::exists(config.data_dir));
  EXPECT_FALSE(std::filesystem::exists(config.master_key_file));
  // admin-token while a server holds the escrow fails and removes its file.
  ASSERT_TRUE(RunInit(config, out).ok()) << out.str();
  auto running = *storage::Escrow::Open(EscrowIn(config),
                                        *storage::MasterKey::FromFile(config.master_key_file));
  const std::string path = dir.path() + "/token";
  EXPECT_EQ(RunAdminToken(config, "x", out, path).code(), StatusCode::kFailedPrecondition);
  EXPECT_FALSE(std::filesystem::exists(path));
}

// Issue 14, finding 5: the default master key lived inside the data dir, so
// every backup of the data dir held the sealed keys and the key to unseal them.
TEST(ServerInitTest, RegressionMasterKeyInsideTheDataDirIsRefusedUnlessAllowed) {
  TempDir dir;
  ServerConfig config;
  config.data_dir = dir.path() + "/data/";
  std::ostringstream out;
  ASSERT_TRUE(RunInit(config, out).ok()) << out.str();
  // The default is beside the data dir, never in it.
  EXPECT_TRUE(std::filesystem::exists(dir.path() + "/data.master.key")) << out.str();
  EXPECT_FALSE(std::filesystem::exists(dir.path() + "/data/master.key"));
  EXPECT_NE(out.str().find(dir.path() + "/data.master.key"), std::string::npos) << out.str();

  TempDir other;
  ServerConfig inside;
  inside.data_dir = other.path() + "/data";
  inside.master_key_file = other.path() + "/data/../data/keys/master.key";
  const Status refused = RunInit(inside, out);
  EXPECT_EQ(refused.code(), StatusCode::kFailedPrecondition) << refused.ToString();
  EXPECT_NE(refused.message().find("--allow-master-key-in-data-dir"), std::string::npos)
      << refused.ToString();
  EXPECT_FALSE(std::filesystem::exists(other.path() + "/data/escrow.db"));
  inside.allow_master_key_in_data_dir = true;
  std::filesystem::create_directories(other.path() + "/data/keys");
  EXPECT_TRUE(RunInit(inside, out).ok());

  // An escrow made with the old default: the key inside, none beside. Opening
  // it says how to move the key, and does not create a new one.
  TempDir legacy;
  ServerConfig old_layout;
  old_layout.data_dir = legacy.path() + "/data";
  old_layout.master_key_file = legacy.path() + "/data/master.key";
  old_layout.allow_master_key_in_data_dir = true;
  ASSERT_TRUE(RunInit(old_layout, out).ok());
  ServerConfig now;
  now.data_dir = old_layout.data_dir;
  const Status moved = RunAdminToken(now, "x", out);
  EXPECT_EQ(moved.code(), StatusCode::kFailedPrecondition) << moved.ToString();
  EXPECT_NE(moved.message().find("mv " + legacy.path() + "/data/master.key " + legacy.path() +
                                 "/data.master.key"),
            std::string::npos)
      << moved.ToString();
  EXPECT_FALSE(std::filesystem::exists(legacy.path() + "/data.master.key"));
}

}  // namespace
}  // namespace pointmark::server
