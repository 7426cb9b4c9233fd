#include "base/cpu_count.h"

#include <sched.h>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <sstream>
#include <thread>

namespace pointmark {
namespace {

std::optional<std::string> ReadSmallFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::optional<long long> ParseInt(std::string_view s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
  long long v = 0;
  auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

std::optional<int> Min(std::optional<int> a, std::optional<int> b) {
  if (!a) return b;
  if (!b) return a;
  return std::min(*a, *b);
}

std::optional<int> FromQuotaAndPeriod(long long quota, long long period) {
  if (quota <= 0 || period <= 0) return std::nullopt;
  return static_cast<int>(std::max<long long>(1, (quota + period - 1) / period));
}

}  // namespace

std::optional<int> CpusFromQuota(std::string_view cpu_max) {
  const size_t space = cpu_max.find(' ');
  if (space == std::string_view::npos) return std::nullopt;
  std::optional<long long> quota = ParseInt(cpu_max.substr(0, space));
  std::optional<long long> period = ParseInt(cpu_max.substr(space + 1));
  if (!quota || !period) return std::nullopt;  // includes "max"
  return FromQuotaAndPeriod(*quota, *period);
}

std::optional<int> CgroupCpuLimit(std::string_view proc_self_cgroup, const std::string& root) {
  std::optional<int> limit;
  std::istringstream lines{std::string(proc_self_cgroup)};
  std::string line;
  while (std::getline(lines, line)) {
    // "ID:CONTROLLERS:PATH"; v2 is "0::PATH".
    const size_t a = line.find(':');
    const size_t b = a == std::string::npos ? a : line.find(':', a + 1);
    if (b == std::string::npos) continue;
    const std::string controllers = line.substr(a + 1, b - a - 1);
    std::string path = line.substr(b + 1);
    if (controllers.empty()) {
      // v2: the cgroup and each ancestor may carry a quota; the tightest rules.
      while (true) {
        const std::string dir = root + (path == "/" ? "" : path);
        if (std::optional<std::string> max = ReadSmallFile(dir + "/cpu.max")) {
          limit = Min(limit, CpusFromQuota(*max));
        }
        if (path.empty() || path == "/") break;
        const size_t slash = path.rfind('/');
        path = slash == 0 || slash == std::string::npos ? "/" : path.substr(0, slash);
      }
    } else if (("," + controllers + ",").find(",cpu,") != std::string::npos) {
      for (const std::string& mount : {controllers, std::string("cpu")}) {
        const std::string dir = root + "/" + mount + (path == "/" ? "" : path);
        std::optional<std::string> quota = ReadSmallFile(dir + "/cpu.cfs_quota_us");
        std::optional<std::string> period = ReadSmallFile(dir + "/cpu.cfs_period_us");
        if (!quota || !period) continue;
        std::optional<long long> q = ParseInt(*quota), p = ParseInt(*period);
        if (q && p) limit = Min(limit, FromQuotaAndPeriod(*q, *p));
        break;
      }
    }
  }
  return limit;
}

int AvailableCpus() {
  static const int cpus = [] {
    int n = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    cpu_set_t set;
    if (sched_getaffinity(0, sizeof set, &set) == 0) n = std::max(1, CPU_COUNT(&set));
    if (std::optional<std::string> cgroup = ReadSmallFile("/proc/self/cgroup")) {
      if (std::optional<int> limit = CgroupCpuLimit(*cgroup, "/sys/fs/cgroup")) {
        n = std::min(n, *limit);
      }
    }
    return std::max(1, n);
  }();
  return cpus;
}

}  // namespace pointmark
