#include "client/progress_reporter.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace pointmark::client {
namespace {

bool StderrIsTerminal() {
  const char* term = std::getenv("TERM");
  return ::isatty(STDERR_FILENO) == 1 && (term == nullptr || std::strcmp(term, "dumb") != 0);
}

int TerminalColumns() {
  struct winsize ws;
  if (::ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 20) return ws.ws_col;
  return 80;
}

}  // namespace

ProgressReporter::ProgressReporter(bool quiet) : enabled_(!quiet && StderrIsTerminal()) {}

ProgressReporter::~ProgressReporter() { Clear(); }

void ProgressReporter::Update(std::string_view stage, double fraction, std::string_view detail) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = std::chrono::steady_clock::now();
  const bool new_stage = stage != stage_;
  fraction = std::clamp(fraction, 0.0, 1.0);
  stage_ = stage;
  detail_ = detail;
  fraction_ = fraction;
  if (new_stage || fraction >= 1.0 || now - last_draw_ >= std::chrono::milliseconds(100)) {
    last_draw_ = now;
    DrawLocked();
  }
}

void ProgressReporter::UpdateBytes(std::string_view stage, uint64_t done, uint64_t total) {
  if (!enabled_) return;
  char detail[64];
  constexpr double kMiB = 1024.0 * 1024.0;
  if (total > 0) {
    std::snprintf(detail, sizeof detail, "%.1f/%.1f MiB", done / kMiB, total / kMiB);
  } else {
    std::snprintf(detail, sizeof detail, "%.1f MiB", done / kMiB);
  }
  Update(stage, total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 0.0, detail);
}

void ProgressReporter::Clear() {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  if (drawn_) std::fputs("\r\033[K", stderr);
  std::fflush(stderr);
  drawn_ = false;
}

void ProgressReporter::DrawLocked() {
  constexpr int kBarWidth = 30;
  const int filled = static_cast<int>(fraction_ * kBarWidth + 0.5);
  std::string line = stage_;
  line.resize(std::max<size_t>(line.size(), 12), ' ');
  line += " [";
  line.append(filled, '#');
  line.append(kBarWidth - filled, '.');
  char pct[16];
  std::snprintf(pct, sizeof pct, "] %3d%% ", static_cast<int>(fraction_ * 100 + 0.5));
  line += pct;
  line += detail_;
  // Never wrap: a wrapped line cannot be overwritten by '\r'.
  const size_t width = static_cast<size_t>(TerminalColumns() - 1);
  if (line.size() > width) line.resize(width);
  std::fprintf(stderr, "\r\033[K%s", line.c_str());
  std::fflush(stderr);
  drawn_ = true;
}

}  // namespace pointmark::client
