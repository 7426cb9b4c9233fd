// Headless Chromium for the tests that look at reports in a real browser
// (Debian's `chromium`): where it is, and one run of it.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <sstream>
#include <string>

namespace pointmark::testing {

// The full path of `name` on PATH, or "" when it is not there.
inline std::string FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return "";
  std::stringstream dirs(path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + name;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return "";
}

// Runs `chromium` headless on the local file `page` with `action`
// ("--screenshot=OUT.png" or "--print-to-pdf=OUT.pdf") in a window of `size`
// ("1000,900"), with its own profile dir and a 60 s limit; output goes to
// `log`. True when it exited 0.
inline bool RunChromium(const std::string& chromium, const std::string& page,
                        const std::string& action, const std::string& size,
                        const std::string& profile, const std::string& log) {
  const std::string cmd = "timeout 60 '" + chromium +
                          "' --headless=new --no-sandbox --disable-gpu --hide-scrollbars "
                          "--no-first-run --disable-extensions --disable-background-networking "
                          "--disable-dev-shm-usage --run-all-compositor-stages-before-draw "
                          "--user-data-dir='" +
                          profile + "' --window-size=" + size + " " + action + " 'file://" + page +
                          "' > '" + log + "' 2>&1";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace pointmark::testing
