#include "base/cpu_count.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>

namespace pointmark {
namespace {

// A fake cgroup tree under a temp dir.
class CgroupTree {
 public:
  CgroupTree() {
    root_ = std::filesystem::temp_directory_path() /
            ("pointmark-cgroup-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(root_);
  }
  ~CgroupTree() { std::filesystem::remove_all(root_); }
  void Write(const std::string& relative, const std::string& text) {
    const std::filesystem::path p = root_ / relative;
    std::filesystem::create_directories(p.parent_path());
    std::ofstream(p) << text;
  }
  std::string root() const { return root_.string(); }

 private:
  std::filesystem::path root_;
};

TEST(CpuCountTest, QuotaRoundsUpAndMaxMeansNone) {
  EXPECT_EQ(CpusFromQuota("200000 100000\n"), 2);
  EXPECT_EQ(CpusFromQuota("150000 100000"), 2);
  EXPECT_EQ(CpusFromQuota("50000 100000"), 1);
  EXPECT_EQ(CpusFromQuota("max 100000\n"), std::nullopt);
  EXPECT_EQ(CpusFromQuota("garbage"), std::nullopt);
  EXPECT_EQ(CpusFromQuota("0 100000"), std::nullopt);
}

// Issue 14, finding 8: workers and core threads defaulted to the host's cores,
// ignoring a container's CPU limit.
TEST(CpuCountTest, RegressionCgroupV2QuotaOfAnAncestorLimitsTheCount) {
  CgroupTree tree;
  tree.Write("kubepods/pod1/ctr/cpu.max", "max 100000\n");
  tree.Write("kubepods/pod1/cpu.max", "250000 100000\n");  // 2.5 CPUs -> 3
  tree.Write("kubepods/cpu.max", "max 100000\n");
  EXPECT_EQ(CgroupCpuLimit("0::/kubepods/pod1/ctr\n", tree.root()), 3);
  tree.Write("kubepods/pod1/ctr/cpu.max", "100000 100000\n");
  EXPECT_EQ(CgroupCpuLimit("0::/kubepods/pod1/ctr\n", tree.root()), 1);
  // A namespaced container sees its own cgroup as "/".
  tree.Write("cpu.max", "400000 100000\n");
  EXPECT_EQ(CgroupCpuLimit("0::/\n", tree.root()), 4);
  EXPECT_EQ(CgroupCpuLimit("0::/elsewhere\n", tree.root()), 4);
}

TEST(CpuCountTest, CgroupV1QuotaAndNoQuota) {
  CgroupTree tree;
  tree.Write("cpu,cpuacct/docker/abc/cpu.cfs_quota_us", "300000\n");
  tree.Write("cpu,cpuacct/docker/abc/cpu.cfs_period_us", "100000\n");
  EXPECT_EQ(CgroupCpuLimit("12:memory:/docker/abc\n4:cpu,cpuacct:/docker/abc\n", tree.root()), 3);
  tree.Write("cpu,cpuacct/docker/abc/cpu.cfs_quota_us", "-1\n");
  EXPECT_EQ(CgroupCpuLimit("4:cpu,cpuacct:/docker/abc\n", tree.root()), std::nullopt);
  EXPECT_EQ(CgroupCpuLimit("", tree.root()), std::nullopt);
}

TEST(CpuCountTest, AvailableCpusIsWithinTheHostsCores) {
  const int n = AvailableCpus();
  EXPECT_GE(n, 1);
  EXPECT_LE(n, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
}

}  // namespace
}  // namespace pointmark
