// The pointmark-lab binary as a user runs it: exit codes and messages of
// verify against a record on disk.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct LabRun {
  int code = -1;
  std::string output;  // stdout and stderr
};

LabRun RunLab(const std::string& args) {
  const std::string command = std::string(POINTMARK_LAB_BIN) + " " + args + " 2>&1";
  LabRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, pipe)) > 0) run.output.append(buf, n);
  const int status = pclose(pipe);
  run.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

class LabCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char pattern[] = "/tmp/pointmark-lab-cli-XXXXXX";
    ASSERT_NE(mkdtemp(pattern), nullptr);
    dir_ = pattern;
    original_ = std::string(POINTMARK_FIXTURES) + "/table_scan_piece.ply";
    ASSERT_EQ(RunLab("keygen --out " + Path("key")).code, 0);
    const LabRun embed = RunLab("embed --quiet --in " + original_ + " --out " + Path("marked.ply") +
                                " --key-file " + Path("key") + " --record " + Path("rec"));
    ASSERT_EQ(embed.code, 0) << embed.output;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string VerifyArgs(const std::string& record) const {
    return "verify --quiet --original " + original_ + " --suspect " + Path("marked.ply") +
           " --key-file " + Path("key") + " --record " + record;
  }

  std::string dir_, original_;
};

// Verify checks the record's checksum beside registration now, no longer
// before it: a corrupt basis must still fail the run, with the input exit
// code (3) and the checksum named, whatever the thread count.
TEST_F(LabCliTest, CorruptRecordBasisFailsVerifyAtAnyThreadCount) {
  const LabRun good = RunLab(VerifyArgs(Path("rec")));
  ASSERT_EQ(good.code, 0) << good.output;
  EXPECT_NE(good.output.find("PRESENT"), std::string::npos) << good.output;

  fs::copy_file(Path("rec"), Path("bad.rec"));
  fs::copy_file(Path("rec.features"), Path("bad.rec.features"));
  const auto size = static_cast<std::streamoff>(fs::file_size(Path("bad.rec")));
  {
    std::fstream f(Path("bad.rec"), std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(size - 64);  // inside the last basis, before the 32-byte checksum
    char c = 0;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x10);
    f.seekp(size - 64);
    f.write(&c, 1);
  }
  for (const char* threads : {"1", "2"}) {
    const LabRun bad = RunLab(VerifyArgs(Path("bad.rec")) + " --threads " + threads);
    EXPECT_EQ(bad.code, 3) << threads << ": " << bad.output;
    EXPECT_NE(bad.output.find("checksum mismatch"), std::string::npos) << bad.output;
    EXPECT_EQ(bad.output.find("PRESENT"), std::string::npos) << bad.output;
  }
  // A missing original is named first only when the record itself is sound.
  const LabRun missing =
      RunLab("verify --quiet --original " + Path("none.ply") + " --suspect " + Path("marked.ply") +
             " --key-file " + Path("key") + " --record " + Path("bad.rec"));
  EXPECT_EQ(missing.code, 3) << missing.output;
  EXPECT_NE(missing.output.find("checksum mismatch"), std::string::npos) << missing.output;
}

}  // namespace
