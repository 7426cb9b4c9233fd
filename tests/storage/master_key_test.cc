#include "storage/master_key.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include "storage/crypto.h"
#include "storage_test_util.h"

namespace pointmark::storage {
namespace {

using testing::TempDir;

const std::string kRaw = std::string("0123456789abcdef0123456789ABCDEF");

TEST(MasterKeyTest, FileHoldsHexOrRawBytes) {
  TempDir dir;
  testing::WriteAll(dir.Sub("hex"), "  " + HexEncode(kRaw) + "\n");
  testing::WriteAll(dir.Sub("raw"), kRaw);
  ::chmod(dir.Sub("hex").c_str(), 0600);
  ::chmod(dir.Sub("raw").c_str(), 0400);
  Result<MasterKey> hex = MasterKey::FromFile(dir.Sub("hex"));
  Result<MasterKey> raw = MasterKey::FromFile(dir.Sub("raw"));
  ASSERT_TRUE(hex.ok()) << hex.status().ToString();
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  EXPECT_EQ(hex->bytes(), kRaw);
  EXPECT_EQ(raw->bytes(), kRaw);

  testing::WriteAll(dir.Sub("short"), HexEncode(kRaw).substr(2));
  testing::WriteAll(dir.Sub("nothex"), std::string(64, 'g'));
  ::chmod(dir.Sub("short").c_str(), 0600);
  ::chmod(dir.Sub("nothex").c_str(), 0600);
  EXPECT_EQ(MasterKey::FromFile(dir.Sub("short")).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MasterKey::FromFile(dir.Sub("nothex")).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MasterKey::FromFile(dir.Sub("absent")).status().code(), StatusCode::kNotFound);
  // Error messages never echo the key file's content.
  Status s = MasterKey::FromFile(dir.Sub("short")).status();
  EXPECT_EQ(s.message().find(HexEncode(kRaw).substr(2, 20)), std::string::npos);
}

TEST(MasterKeyTest, EnvironmentVariableHoldsHex) {
  ::setenv("PM_TEST_MASTER_KEY", HexEncode(kRaw).c_str(), 1);
  Result<MasterKey> k = MasterKey::FromEnv("PM_TEST_MASTER_KEY");
  ASSERT_TRUE(k.ok());
  EXPECT_EQ(k->bytes(), kRaw);
  ::setenv("PM_TEST_MASTER_KEY", "abcd", 1);
  EXPECT_EQ(MasterKey::FromEnv("PM_TEST_MASTER_KEY").status().code(), StatusCode::kInvalidArgument);
  ::unsetenv("PM_TEST_MASTER_KEY");
  EXPECT_EQ(MasterKey::FromEnv("PM_TEST_MASTER_KEY").status().code(), StatusCode::kNotFound);
}

TEST(MasterKeyTest, CreateFileWritesA0600HexFileOnce) {
  TempDir dir;
  const std::string path = dir.Sub("master.key");
  Result<MasterKey> created = MasterKey::CreateFile(path);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  struct stat st;
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(testing::ReadAll(path), HexEncode(created->bytes()) + "\n");
  EXPECT_EQ(MasterKey::FromFile(path)->bytes(), created->bytes());
  EXPECT_EQ(MasterKey::CreateFile(path).status().code(), StatusCode::kAlreadyExists);
  EXPECT_NE(MasterKey::CreateFile(dir.Sub("other"))->bytes(), created->bytes());
}

TEST(MasterKeyTest, LoadPolicy) {
  TempDir dir;
  MasterKeyOptions o;
  o.file = dir.Sub("k");
  EXPECT_EQ(MasterKey::Load(o).status().code(), StatusCode::kNotFound);
  o.create_if_missing = true;
  Result<MasterKey> first = MasterKey::Load(o);
  ASSERT_TRUE(first.ok());
  Result<MasterKey> second = MasterKey::Load(o);  // now it exists: read, not recreated
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(first->bytes(), second->bytes());

  MasterKeyOptions env;
  env.env_var = "PM_TEST_MASTER_KEY_2";
  ::setenv("PM_TEST_MASTER_KEY_2", HexEncode(kRaw).c_str(), 1);
  EXPECT_EQ(MasterKey::Load(env)->bytes(), kRaw);
  ::unsetenv("PM_TEST_MASTER_KEY_2");
}

// Issue 14, finding 5: any file mode was accepted for the master key.
TEST(MasterKeyTest, RegressionKeyFileReadableByOthersOrWritableByItsGroupIsRefused) {
  TempDir dir;
  const std::string path = dir.Sub("k");
  testing::WriteAll(path, HexEncode(kRaw) + "\n");
  for (mode_t mode : {0644, 0604, 0620, 0601}) {
    SCOPED_TRACE(mode);
    ::chmod(path.c_str(), mode);
    const Status s = MasterKey::FromFile(path).status();
    EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
    EXPECT_NE(s.message().find("chmod 600 " + path), std::string::npos) << s.message();
    EXPECT_EQ(s.message().find(HexEncode(kRaw)), std::string::npos);
  }
  // Owner only, or readable by the process's own group (a Kubernetes Secret
  // mounted 0440 with the pod's fsGroup).
  for (mode_t mode : {0600, 0400, 0640, 0440}) {
    SCOPED_TRACE(mode);
    ::chmod(path.c_str(), mode);
    EXPECT_TRUE(MasterKey::FromFile(path).ok());
  }
  // A group that is not ours may not read it.
  ::chmod(path.c_str(), 0640);
  if (::chown(path.c_str(), static_cast<uid_t>(-1), ::getegid() + 1) == 0) {
    const Status s = MasterKey::FromFile(path).status();
    EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
    EXPECT_NE(s.message().find("another group"), std::string::npos) << s.message();
  }
}

// Issue 14, finding 5: POINTMARK_MASTER_KEY stayed in the environment, where
// child processes and /proc/PID/environ see it.
TEST(MasterKeyTest, RegressionEnvironmentVariableIsWipedAfterReading) {
  MasterKeyOptions env;
  env.env_var = "PM_TEST_MASTER_KEY_3";
  ::setenv("PM_TEST_MASTER_KEY_3", HexEncode(kRaw).c_str(), 1);
  EXPECT_EQ(MasterKey::Load(env)->bytes(), kRaw);
  EXPECT_EQ(std::getenv("PM_TEST_MASTER_KEY_3"), nullptr);
  env.clear_env_after_read = false;
  ::setenv("PM_TEST_MASTER_KEY_3", HexEncode(kRaw).c_str(), 1);
  EXPECT_TRUE(MasterKey::Load(env).ok());
  EXPECT_NE(std::getenv("PM_TEST_MASTER_KEY_3"), nullptr);
  ::unsetenv("PM_TEST_MASTER_KEY_3");
}

TEST(MasterKeyTest, FromBytesChecksLength) {
  EXPECT_EQ(MasterKey::FromBytes("short").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MasterKey::FromBytes(kRaw)->bytes(), kRaw);
}

}  // namespace
}  // namespace pointmark::storage
