// How many CPUs this process may really use. std::thread::hardware_concurrency
// counts the host's cores; in a container limited to 2 CPUs on a 64-core node
// that oversubscribes every pool 32 times.
//
// Thread safety: all functions are thread-safe.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace pointmark {

// The CPUs in this process's affinity mask, lowered to its cgroup CPU quota
// (v2 cpu.max of its cgroup and every ancestor; v1 cpu.cfs_quota_us /
// cpu.cfs_period_us), the quota rounded up; at least 1. Read once, then cached.
int AvailableCpus();

// The quota part of AvailableCpus, for a given /proc/self/cgroup text and
// cgroup mount root (tests point it at a fake tree). nullopt: no quota.
std::optional<int> CgroupCpuLimit(std::string_view proc_self_cgroup, const std::string& root);

// "150000 100000" -> 2; "max 100000" or malformed -> nullopt.
std::optional<int> CpusFromQuota(std::string_view cpu_max);

}  // namespace pointmark
